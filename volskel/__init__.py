"""volskel: animation skeletons for 3D character meshes from volumetric networks.

Pipeline (each stage importable on its own):
    io/        meshes in, normalization, rigs in and out (RigNet text, glTF/GLB, BVH)
    features/  the 5-channel volumetric representation of a mesh
    model/     the stacked 3D hourglass network and its runtimes (torch, onnxruntime)
    skeleton/  joints and bones from the network's probability maps
    data/      datasets, procedural creatures, training targets, augmentation
    train/     the training loop
    eval/      metrics, baselines and reports
    skin/      skinning weights (geodesic voxel binding)
"""

__version__ = "0.1.0"

from . import lazy_numpy as _lazy_numpy

_lazy_numpy.install()  # numpy.f2py and .testing load on first use, not with scipy

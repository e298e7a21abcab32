"""Defaults the command line shows in its help, kept free of heavy imports so that
``volskel --help`` and argument errors load no numpy, trimesh, torch or onnxruntime."""

#: The paper's granularity control (5th percentile of the local shape diameter near the bones,
#: in units of the model's longest side) when the user gives none.
DEFAULT_GRANULARITY = 0.02
#: Meshes with more faces are refused (``--max-faces``).
DEFAULT_MAX_FACES = 5_000_000
#: Axis names for ``--up`` / ``--front``: (coordinate index, sign).
AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}

#: ``--backend`` choices; 'auto': ``volskel.model.runtime.auto_backend``.
BACKENDS = ("auto", "onnx", "openvino", "torch")
BACKEND_HELP = ("the network's runtime (default auto: the one of lower total cost, see docs/backends-and-speed.md); "
                "pin one where "
                "figures or files must match another machine's: torch runs bf16 on CPUs with AMX-BF16")

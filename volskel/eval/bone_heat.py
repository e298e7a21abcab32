"""Blender's automatic weights (bone heat, Baran & Popović 2007) on a given skeleton: the skinning
baseline, what a user would otherwise click (Object > Parent > With Automatic Weights).

Runs Debian's ``blender`` headless on the mesh and the skeleton, each joint a bone (one per child,
so a joint with several children gets each of its bones' heat; a leaf joint a bone along its
parent's direction, half its parent bone long, as Blender's glTF importer makes one), and reads
the vertex groups back, per joint. Blender's own output is kept: "failed to find a solution" and
the vertices it leaves without weight are results, not errors.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import VolskelError
from ..rig import Skeleton

#: What Blender prints when the heat diffusion has no solution for some bone.
NO_SOLUTION = "failed to find solution"

# Runs inside Blender: the mesh from arrays (vertex order kept), an armature of segment bones,
# Parent With Automatic Weights, the vertex groups out. Blender has no array access to vertex
# groups, hence the loop over vertices inside Blender.
_SCRIPT = r"""
import json, sys
import bpy, numpy as np
job = json.load(open(sys.argv[sys.argv.index("--") + 1]))
data = np.load(job["input"])
v, f = data["vertices"], data["faces"]
bpy.ops.wm.read_factory_settings(use_empty=True)
me = bpy.data.meshes.new("m")
me.from_pydata(v.tolist(), [], f.tolist())
me.update()
ob = bpy.data.objects.new("m", me)
bpy.context.scene.collection.objects.link(ob)
arm = bpy.data.armatures.new("a")
ao = bpy.data.objects.new("a", arm)
bpy.context.scene.collection.objects.link(ao)
bpy.context.view_layer.objects.active = ao
bpy.ops.object.mode_set(mode="EDIT")
for name, head, tail in job["bones"]:
    b = arm.edit_bones.new(name)
    b.head, b.tail = head, tail
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.object.select_all(action="DESELECT")
ob.select_set(True)
ao.select_set(True)
bpy.context.view_layer.objects.active = ao
bpy.ops.object.parent_set(type="ARMATURE_AUTO")
index = {g.index: g.name for g in ob.vertex_groups}
rows, cols, vals = [], [], []
for vert in me.vertices:
    for g in vert.groups:
        if g.weight > 0:
            rows.append(vert.index); cols.append(index[g.group]); vals.append(g.weight)
json.dump({"rows": rows, "bones": cols, "weights": vals}, open(job["output"], "w"))
"""


def blender_available() -> bool:
    return shutil.which("blender") is not None


def segment_bones(skel: Skeleton, scale: float = 1.0) -> tuple[list, np.ndarray]:
    """The armature bone heat runs on: [(name, head, tail)] with coordinates times ``scale``, and
    (B,) the joint each bone belongs to. A joint gets one bone to each child and a leaf one along
    its parent bone's direction, half as long; bones shorter than 1e-6 are left out (Blender
    deletes them)."""
    bones, owner = [], []
    p = skel.positions * scale
    for j in range(len(skel)):
        kids = skel.children(j)
        ends = [p[c] for c in kids]
        if not len(kids) and skel.parents[j] >= 0:
            ends = [p[j] + 0.5 * (p[j] - p[skel.parents[j]])]
        for k, end in enumerate(ends):
            if np.linalg.norm(end - p[j]) > 1e-6:
                bones.append((f"b{j}_{k}", p[j].tolist(), np.asarray(end).tolist()))
                owner.append(j)
    return bones, np.asarray(owner, dtype=np.int64)


def bone_heat_weights(vertices: np.ndarray, faces: np.ndarray, skel: Skeleton, timeout: float = 600.0
                      ) -> tuple[sp.csr_matrix, dict]:
    """(V,J) Blender automatic weights for the mesh and the skeleton (same frame), rows summing to
    1 where Blender weighted the vertex and 0 where it did not, and {"no_solution": bool,
    "unweighted": share of vertices, "seconds"}. Raises VolskelError when Blender is missing, fails
    or runs past ``timeout`` seconds."""
    import time

    if not blender_available():
        raise VolskelError("blender is not installed (apt-get install blender python3-numpy)")
    v = np.asarray(vertices, dtype=np.float64)
    lo, size = v.min(axis=0), max(float(np.ptp(v, axis=0).max()), 1e-300)
    scale = 2.0 / size  # a character about 2 m tall: Blender's heat solver has absolute epsilons
    bones, owner = segment_bones(skel.with_positions(skel.positions - lo), scale)
    with tempfile.TemporaryDirectory(prefix="volskel-heat-") as tmp:
        tmp = Path(tmp)
        np.savez(tmp / "in.npz", vertices=(v - lo) * scale, faces=np.asarray(faces, dtype=np.int64))
        job = {"input": str(tmp / "in.npz"), "output": str(tmp / "out.json"), "bones": bones}
        (tmp / "job.json").write_text(json.dumps(job))
        (tmp / "heat.py").write_text(_SCRIPT)
        t0 = time.perf_counter()
        try:
            run = subprocess.run(["blender", "-b", "--factory-startup", "--python-exit-code", "3",
                                  "--python", str(tmp / "heat.py"), "--", str(tmp / "job.json")],
                                 capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise VolskelError(f"blender ran past {timeout:g} s") from None
        seconds = time.perf_counter() - t0
        if run.returncode != 0 or not (tmp / "out.json").is_file():
            tail = (run.stderr or run.stdout).strip().splitlines()[-1:] or ["no output"]
            raise VolskelError(f"blender failed (exit {run.returncode}): {tail[0][:160]}")
        out = json.loads((tmp / "out.json").read_text())
    joint_of_bone = {name: int(owner[i]) for i, (name, _, _) in enumerate(bones)}
    cols = np.array([joint_of_bone[name] for name in out["bones"]], dtype=np.int64)
    W = sp.csr_matrix((np.asarray(out["weights"], dtype=np.float64), (np.asarray(out["rows"], dtype=np.int64), cols)),
                      shape=(len(v), len(skel)))  # duplicates (a joint's several bones) are summed
    total = np.asarray(W.sum(axis=1)).ravel()
    W = sp.diags(np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)) @ W
    return W.tocsr(), {"no_solution": NO_SOLUTION in (run.stdout + run.stderr), "unweighted": float(np.mean(total <= 0)),
                       "seconds": seconds}

"""Whole-process timings, as a user times them: start to exit, repeated, median and spread.

    python bench/process.py [--mesh M | --soup21k] [--repeat 5] [--backend auto|onnx|openvino|torch] [--batch 20] [--jobs 2]
                            [--checkout DIR] [--against DIR] [--subdivide F] [--detail]

Times ``volskel --help``, one mesh to .txt, one mesh to .glb (skinned), and a batch of BATCH
copies of the mesh to .glb (per mesh; ``--jobs`` passed on when given, else volskel's default),
each after one warm-up run; prints the median and the min–max of the runs, the stages of one prediction (``-v``), and the
heaviest imports of the predict command (``python -X importtime``). ``--checkout DIR`` times
another checkout of volskel (e.g. ``git worktree add /tmp/before HEAD~1``) with this Python: its
processes run in DIR with DIR first on the path, since ``python -m volskel`` finds the package in
the working directory before the installed one. ``--against DIR`` times a second checkout in the
same runs, alternating: each repeat runs one command of each checkout in turn, so a drift of the
VM's speed (20% and more within minutes on a shared 2-core VM) falls on both alike. Each line
gives the median wall time and the median CPU time (user + system, the process and its
children), which the host's steal (printed, from /proc/stat) does not inflate as much, and the
machine's pace is printed too: a fixed forward pass of the shipped model, timed in this process
once a round, which takes 0.30 s on a quiet 2-core EPYC and nearly twice that when its host is busy.
``--subdivide F`` times a denser copy of the mesh: the first fraction F of its faces split in
four (trimesh), e.g. a 20k-vertex character from a smaller one. ``--soup21k`` times the character
of bench/predict.py (``volskel.data.primitives.soup_humanoid()``: 21,074 vertices, 19 pieces), the
20k-vertex character whose stage timings issue 16 quotes. ``--detail`` times every prediction with
the detail stage (``volskel predict --detail``).
"""

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def forward_pass_timer():
    """A fixed piece of work to tell the machine's pace at a moment: () -> seconds of one forward
    pass of the shipped model through onnxruntime, in this process, on zeros. The processes'
    times move with it when the VM's host is busy (0.30 s on a quiet 2-core EPYC, 0.55-0.75 s on a
    busy one, at 0-2% steal)."""
    import numpy as np
    import onnxruntime as ort

    from volskel.model.runtime import shipped_model_path
    from volskel.parallel import cpu_budget

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = cpu_budget()
    session = ort.InferenceSession(str(shipped_model_path()), opts, providers=["CPUExecutionProvider"])
    grid = int(session.get_inputs()[0].shape[2])
    feeds = {"features": np.zeros((1, 5, grid, grid, grid), np.float32), "granularity": np.full(1, 0.02, np.float32)}
    session.run(None, feeds)

    def seconds() -> float:
        t0 = time.perf_counter()
        session.run(None, feeds)
        return time.perf_counter() - t0

    return seconds


def timed(cmd: list[str], repeat: int, wheres: list[dict], each_round=None) -> list[list[tuple[float, float]]]:
    """(wall, CPU) seconds of ``repeat`` runs of ``cmd`` in each of ``wheres`` (subprocess keywords),
    alternating, after one warm-up run in each (file cache, bytecode). CPU: user + system time of
    the process and every child it waited for (the forked marches, --jobs workers). ``each_round``:
    a callable run before each round (the machine's pace)."""
    for where in wheres:
        subprocess.run(cmd, capture_output=True, check=True, **where)
    out = [[] for _ in wheres]
    for _ in range(repeat):
        if each_round is not None:
            each_round()
        for runs, where in zip(out, wheres):
            r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=True, **where)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            runs.append((time.perf_counter() - t0, r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime))
    return out


def report(label: str, runs: list[list[tuple[float, float]]], names: list[str], per: int = 1) -> None:
    for pairs, name in zip(runs, names):
        s = [wall / per for wall, _ in pairs]
        cpu = statistics.median(c / per for _, c in pairs)
        tag = f" [{name}]" if len(names) > 1 else ""
        print(f"{label + tag:<44s} median {statistics.median(s):6.2f} s   (min {min(s):.2f}, max {max(s):.2f}, "
              f"n={len(s)}; CPU {cpu:.2f} s)")


def cpu_ticks() -> list[int] | None:
    """The machine's CPU time counters (/proc/stat: user, nice, system, idle, iowait, irq, softirq,
    steal), or None off Linux."""
    try:
        return [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mesh", default=str(ROOT / "examples" / "soup_humanoid.glb"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--batch", type=int, default=20)
    ap.add_argument("--jobs", type=int, help="the batch's --jobs (default: none given, volskel's own default)")
    ap.add_argument("--checkout", default=str(ROOT), help="the volskel checkout to time (default: this one)")
    ap.add_argument("--against", help="a second checkout, timed in the same runs, alternating with the first")
    ap.add_argument("--subdivide", type=float, default=0.0, help="split the first fraction F of the faces in four")
    ap.add_argument("--soup21k", action="store_true",
                    help="time bench/predict.py's character instead of --mesh: 21,074 vertices in 19 pieces")
    ap.add_argument("--detail", action="store_true", help="predict with the detail stage (--detail)")
    args = ap.parse_args()
    stage = ["--detail"] if args.detail else []
    exe = [sys.executable, "-m", "volskel"]
    checkouts = [Path(c).resolve() for c in filter(None, [args.checkout, args.against])]
    names = [c.name for c in checkouts] if len({c.name for c in checkouts}) == len(checkouts) else [str(c) for c in checkouts]
    # as a user runs it: Python writes bytecode on the warm-up run and reads it after (with
    # PYTHONDONTWRITEBYTECODE set, as in some CI and sandbox shells, every run compiles volskel's
    # ~50 modules again: 0.07 s more)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    wheres = [{"cwd": c, "env": dict(env, PYTHONPATH=os.pathsep.join(filter(None, [str(c), os.environ.get("PYTHONPATH")])))}
              for c in checkouts]
    where = wheres[0]
    tmp = Path(tempfile.mkdtemp())
    mesh = Path(args.mesh).resolve()
    if args.soup21k:  # the 20k-vertex character of issue 16's stage timings (bench/predict.py)
        from volskel.data.primitives import soup_humanoid

        mesh = tmp / "soup_humanoid_21k.glb"
        soup_humanoid().export(mesh)
    if args.subdivide > 0:
        import numpy as np
        import trimesh

        m = trimesh.load(mesh, force="mesh", process=False)
        m = m.subdivide(face_index=np.arange(int(args.subdivide * len(m.faces))))
        mesh = tmp / f"{mesh.stem}_dense.obj"
        m.export(mesh)
        print(f"{mesh.name}: {len(m.vertices)} vertices, {len(m.faces)} faces")
    print("volskel in " + " and ".join(map(str, checkouts)) + (", alternating" if len(checkouts) > 1 else ""))
    forward_pass, paces = forward_pass_timer(), []
    ticks0 = cpu_ticks()
    report("volskel --help", timed(exe + ["--help"], args.repeat, wheres), names)
    for ext in ("txt", "glb"):
        report(f"predict {mesh.name} -o X.{ext}",
               timed(exe + ["predict", str(mesh), "-o", str(tmp / f"x.{ext}"), "--backend", args.backend] + stage, args.repeat,
                     wheres, lambda: paces.append(forward_pass())), names)
    if args.batch:
        folder = tmp / "batch"
        folder.mkdir()
        for i in range(args.batch):
            shutil.copy(mesh, folder / f"m{i:02d}{mesh.suffix}")
        jobs = ["--jobs", str(args.jobs)] if args.jobs else []
        t = timed(exe + ["predict", str(folder), "-o", str(tmp / "out"), "--backend", args.backend] + jobs + stage, 1,
                  wheres)
        report(f"batch of {args.batch} -> .glb, per mesh" + (f" (--jobs {args.jobs})" if jobs else " (default --jobs)"), t, names,
               per=args.batch)
    print(f"the machine's pace: one forward pass of the shipped model (onnxruntime, in this process, once a "
          f"round) median {statistics.median(paces):.2f} s (min {min(paces):.2f}, max {max(paces):.2f})")
    ticks1 = cpu_ticks()
    if ticks0 and ticks1:  # a VM whose host runs others: their share of this machine's time
        d = [b - a for a, b in zip(ticks0, ticks1)]
        busy = sum(d) - d[3] - d[4]
        print(f"host steal during the runs: {100 * d[7] / max(busy, 1):.0f}% of the busy CPU time "
              "(time this VM wanted and the host gave others)")
    r = subprocess.run(exe + ["predict", str(mesh), "-o", str(tmp / "v.glb"), "--backend", args.backend, "-v"] + stage,
                       capture_output=True, text=True, **where)
    print("stages of one predict -o X.glb (-v):")
    for line in (r.stdout + r.stderr).splitlines()[1:]:
        print("  " + line.strip())
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", "import volskel.commands.predict as p, "
                        "volskel.pipeline, volskel.model.runtime, volskel.skin"], capture_output=True, text=True, **where)
    rows = []
    for line in r.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            rows.append((int(parts[1]), parts[2].rstrip()))
    print("heaviest imports of predict (cumulative ms):")
    for us, name in sorted(rows, reverse=True)[:8]:
        print(f"  {us / 1000:7.0f}  {name.strip()}")


if __name__ == "__main__":
    main()

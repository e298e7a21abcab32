"""volskel's walk retargeted onto the humanoid characters of a dataset split: on the artist's rig
(the artist's skeleton and weights) and on volskel's predicted rig.

    python bench/retarget.py --dataset data/zeroad --split test --dataset data/stk --split val

Printed per character (a humanoid: its artist's rig names both arms and both legs, see
``bench/profile_joints.py``): the largest per-frame difference of an elbow or knee angle from the
source's (degrees), the largest foot slide during the source's stance (% of the rig's leg
length) and the share of edges stretched more than 2x over the walk by the rig's own weights
(``volskel.eval.metrics.retarget_scores``); a rig the walk cannot drive says why.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from profile_joints import humanoids  # noqa: E402
from volskel.errors import InputError  # noqa: E402
from volskel.eval.metrics import retarget_scores  # noqa: E402
from volskel.motion.retarget import retarget  # noqa: E402
from volskel.motion.walk import walk  # noqa: E402


def scored(motion, skel, vertices, faces) -> str:
    try:
        r = retarget_scores(motion, skel, retarget(skel, motion), vertices, faces)
    except InputError as exc:
        return str(exc).split(" (")[0]
    return f"{r['hinge_error']:.1f} / {100 * r['foot_slide']:.1f}% / {100 * r['stretch']:.2f}%"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", action="append", required=True, help="a dataset folder (repeat with --split)")
    ap.add_argument("--split", action="append", required=True, help="its split (train, val, test)")
    args = ap.parse_args()
    from volskel.model.runtime import Predictor
    from volskel.pipeline import predict_skeleton
    from volskel.skin import skin_mesh

    predictor, motion = Predictor(None), walk()
    print("| character | artist's rig: hinge ° / slide / stretch | volskel's rig: hinge ° / slide / stretch |")
    print("|---|---|---|")
    for folder, split, name, ref, mesh in humanoids(args.dataset, args.split):
        pred = predict_skeleton(mesh, predictor)
        rig = skin_mesh(mesh, pred.skeleton, pred.features)
        print(f"| {folder.name} {split} `{name}` | {scored(motion, ref, mesh.vertices, mesh.faces)} | "
              f"{scored(motion, rig, mesh.vertices, mesh.faces)} |", flush=True)


if __name__ == "__main__":
    main()

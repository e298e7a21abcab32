"""Open a volskel .glb in Godot 3 (Debian's ``godot3``, headless under ``xvfb-run``) and check
what Godot makes of its rig: the bones as Godot names them, the dead ones (a bone turned 30°
alone moves no vertex, skinned as Godot skins the imported surface: bone global pose × the skin's
bind pose with the imported weights), and optionally Godot's own render of the rig posed and of
its left hand with every finger curled.

    python bench/godot_check.py RIG.glb [OUT.png]

Needs ``apt-get install godot3 xvfb``. The project is a temporary folder: the editor imports the
.glb (``--editor --quit``), then ``bench/godot/check.gd`` runs as the main loop.
"""

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
GODOT = ["xvfb-run", "-a", "-s", "-screen 0 800x600x24", "godot3", "--video-driver", "GLES2"]
NOISE = re.compile(r"ALSA|free_static|memory\.cpp|^\s*At: |locale|audio|init_device|^\s*$")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("rig", type=Path)
    ap.add_argument("png", nargs="?", type=Path)
    args = ap.parse_args()
    if not shutil.which("godot3") or not shutil.which("xvfb-run"):
        sys.exit("needs godot3 and xvfb-run: apt-get install godot3 xvfb")
    with tempfile.TemporaryDirectory() as tmp:
        proj = Path(tmp)
        (proj / "project.godot").write_text('config_version=4\n\n[application]\nconfig/name="volskel check"\n')
        shutil.copy(args.rig, proj / "rig.glb")
        shutil.copy(HERE / "godot" / "check.gd", proj / "check.gd")
        # the editor imports the .glb and then aborts on its way out (Godot 3.2 under xvfb): the
        # imported scene is what counts
        subprocess.run(GODOT + ["--path", str(proj), "--editor", "--quit"], capture_output=True, timeout=600)
        if not list((proj / ".import").glob("rig.glb-*.scn")):
            sys.exit("Godot did not import the .glb")
        cmd = GODOT + ["--resolution", "480x560", "--path", str(proj), "-s", "check.gd"]
        if args.png:
            cmd.append(str(args.png.resolve()))
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        print("\n".join(line for line in (run.stdout + run.stderr).splitlines() if not NOISE.search(line)))


if __name__ == "__main__":
    main()

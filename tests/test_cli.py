"""How the console command ends: at once, with main()'s code, and quietly when its reader leaves."""

import subprocess
import sys
from pathlib import Path


def test_the_command_exits_at_once_with_mains_code_and_complete_files(tmp_path):
    """`python -m volskel` leaves without the interpreter's teardown (os._exit), after main()'s
    exit code and every output are out: a written rig, an error's one line and code 2."""
    example = Path(__file__).resolve().parents[1] / "examples" / "soup_humanoid.glb"
    out = tmp_path / "x.txt"
    r = subprocess.run([sys.executable, "-m", "volskel", "predict", str(example), "-o", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "joints ->" in r.stdout, r.stderr
    assert out.read_text().count("\njoints ") + out.read_text().startswith("joints ") >= 10
    r = subprocess.run([sys.executable, "-m", "volskel", "predict", str(tmp_path / "none.obj")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.strip() == f"volskel: error: no such file or folder: {tmp_path / 'none.obj'}"


def test_a_reader_that_leaves_early_ends_the_command_quietly():
    """`volskel ... | head -1`: once the pipe closes, the command stops with code 141 (128 +
    SIGPIPE, as a shell reports it) and no 'internal error' line."""
    code = ("import volskel.commands.predict as p\n"
            "p.cmd_predict = lambda args: [print('x' * 99) for _ in range(100_000)] and 0\n"
            "import sys\nsys.argv = ['volskel', 'predict', 'any.obj']\n"
            "from volskel.cli import run\nrun()\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141 and err == "", err

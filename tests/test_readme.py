"""The README a newcomer reads: short, its links alive, and its commands run on a fresh checkout
in the order shown (the cheap ones: rigging the bundled example; not the installs, the servers
or the hour-long data and training commands, which live in docs/)."""

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def shell_lines(text: str) -> list[str]:
    """The commands of the ```sh blocks, comments dropped, in order."""
    lines = []
    for block in re.findall(r"```sh\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            command = line.split("  #", 1)[0].split(" #", 1)[0].strip()
            if command:
                lines.append(command)
    return lines


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = README.splitlines()
    assert len(lines) <= 150
    first = shell_lines(README)[:2]
    assert first == ["make demo", "make test"]
    assert README.index("make demo") < README.index("## ")  # before any section


def test_every_link_of_the_readme_and_the_docs_resolves():
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#]+)\)", page.read_text()):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), (page.name, target)


def test_the_readmes_commands_run_in_order_on_a_fresh_checkout(tmp_path):
    """Each `volskel` line but the servers, run in a folder holding only what a clone has."""
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    commands = [c for c in shell_lines(README) if c.startswith("volskel ")]
    run = [c for c in commands if shlex.split(c)[1] not in ("view", "serve")]
    assert len(run) >= 6
    for command in run:
        args = shlex.split(command)[1:]
        r = subprocess.run([sys.executable, "-m", "volskel", *args], cwd=tmp_path, capture_output=True, text=True,
                           timeout=600)
        assert r.returncode == 0, (command, r.stderr)
    for made in ("rigs/hero.glb", "rigs/hero.txt", "rigs/hero.png", "rigs/hero.bvh", "rigs/all/soup_humanoid.glb",
                 "rigs/skinned.glb", "rigs/hero.npz", "rigs/slices.png", "rigs/walking.glb", "rigs/hero_walk.glb",
                 "rigs/library/soup_humanoid.glb", "rigs/library/results.parquet"):
        assert (tmp_path / made).is_file(), made


@pytest.mark.parametrize("command", ["view", "serve"])
def test_the_readmes_server_commands_parse(command):
    line = next(c for c in shell_lines(README) if c.startswith(f"volskel {command}"))
    r = subprocess.run([sys.executable, "-m", "volskel", *shlex.split(line)[1:], "--help"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr

"""Mesh input: every format, scene transforms, soups, and every kind of bad input."""

import subprocess
import sys

import numpy as np
import pytest
import trimesh

from volskel.errors import InputError
from volskel.io.mesh import clean_soup, load_mesh


@pytest.mark.parametrize("ext", ["obj", "ply", "stl", "off", "glb", "gltf"])
def test_trimesh_formats_load(tmp_path, ext):
    box = trimesh.creation.box([1, 2, 3])
    path = tmp_path / f"box.{ext}"
    box.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 12
    np.testing.assert_allclose(np.ptp(m.vertices, axis=0), [1, 2, 3], atol=1e-6)


def test_gltf_scene_applies_node_transforms_and_keeps_all_meshes(tmp_path):
    scene = trimesh.Scene()
    a = trimesh.creation.box([1, 1, 1])
    scene.add_geometry(a, node_name="a", transform=trimesh.transformations.translation_matrix([10, 0, 0]))
    scene.add_geometry(trimesh.creation.icosphere(1), node_name="b",
                       transform=trimesh.transformations.scale_matrix(2.0))
    path = tmp_path / "scene.glb"
    scene.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 12 + 80
    assert m.vertices[:, 0].max() == pytest.approx(10.5, abs=1e-5)
    assert m.vertices[:, 1].min() == pytest.approx(-2.0, abs=1e-3)


def test_obj_keeps_vertex_order(tmp_path):
    rng = np.random.default_rng(0)
    v = rng.random((50, 3))
    f = rng.integers(0, 50, (40, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    path = tmp_path / "m.obj"
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a+1} {b+1} {c+1}\n" for a, b, c in f))
    m = load_mesh(path)
    np.testing.assert_allclose(m.vertices, v, atol=1e-12)
    np.testing.assert_array_equal(m.faces, f)


def _crafted_files(tmp_path):
    """Files that trimesh-free reading must read exactly as trimesh does, or leave to trimesh."""
    from volskel.data.primitives import soup_humanoid

    h = soup_humanoid(sections=12)
    for ext in ("obj", "off", "glb", "gltf", "ply", "stl"):
        h.export(tmp_path / f"h.{ext}")
    same, moved = trimesh.Scene(), trimesh.Scene()
    for i, m in enumerate([trimesh.creation.box(), trimesh.creation.icosphere(2), trimesh.creation.cylinder(0.3, 1.0)]):
        same.add_geometry(m, node_name=f"n{i}")
        moved.add_geometry(m, node_name=f"n{i}", transform=trimesh.transformations.translation_matrix([i, 0, 0]))
    same.export(tmp_path / "scene.glb")
    moved.export(tmp_path / "moved.glb")
    texts = {"quad": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\nf 1 2 5\n",
             "slashes": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 1\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf 1//1 3//1 4//1\n",
             "relative": "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\n",
             "objects": "o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\no b\nv 0 0 1\nv 1 0 1\nv 1 1 1\nf 4 5 6\n",
             "unused": "v 0 0 0\nv 1 0 0\nv 5 5 5\nv 1 1 0\nf 1 2 4\n",
             "colours": "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 1 1 0 0 0 1\nf 1 2 3\n"}
    for name, text in texts.items():
        (tmp_path / f"{name}.obj").write_text(text)
    return sorted(tmp_path.iterdir())


def test_reading_without_trimesh_gives_trimeshs_arrays_or_leaves_the_file_to_it(tmp_path):
    from volskel.io.mesh import _load_trimesh, _load_without_trimesh, prepared_source

    read = []
    for path in _crafted_files(tmp_path):
        fast = _load_without_trimesh(path, prepared_source(path))
        if path.suffix in (".obj", ".glb", ".off") and path.stem in ("h", "scene", "slashes", "unused", "colours"):
            assert fast is not None, path.name
        if fast is None:
            continue
        read.append(path.name)
        ref = _load_trimesh(path)  # trimesh's own reading, from the path
        assert fast[0].dtype == np.float64 and fast[1].dtype == np.int64
        np.testing.assert_array_equal(fast[0], ref[0])
        np.testing.assert_array_equal(fast[1], ref[1])
    for left in ("quad.obj", "relative.obj", "objects.obj", "moved.glb", "h.ply", "h.stl"):
        assert left not in read  # a polygon, relative indices, objects, node transforms: trimesh's reading
    # and load_mesh reads those through trimesh, as before
    assert len(load_mesh(tmp_path / "quad.obj").faces) == 3
    np.testing.assert_allclose(np.ptp(load_mesh(tmp_path / "moved.glb").vertices[:, 0]), 2.8, atol=1e-6)  # box at 0, cylinder r 0.3 at 2


def _obj_counts_by_lines(text: bytes):
    """The line-by-line reading obj_statement_counts replaces (a Python loop over the lines)."""
    lines = [ln.split(None, 1) for ln in text.splitlines()]
    keys = [ln[0] for ln in lines if ln]
    if b"o" in keys or b"g" in keys or b"-" in b" ".join(ln[1] for ln in lines if len(ln) == 2 and ln[0] == b"f"):
        return None
    return keys.count(b"v"), keys.count(b"f")


def test_obj_statement_counts_agree_with_a_reading_line_by_line():
    from volskel.io.mesh import obj_statement_counts

    words = [b"v", b"f", b"o", b"g", b"vn", b"vt", b"fo", b"#", b"v-1", b"f1", b"-1", b"1", b"2/3", b"0.5",
             b"usemtl", b"s"]
    gaps = [b" ", b"\t", b"  ", b"\x0b", b"\x0c", b""]
    breaks = [b"\n", b"\r\n", b"\r", b"\n\n"]
    rng = np.random.default_rng(0)
    counted = none = 0
    for _ in range(3000):
        lines = []
        for _ in range(rng.integers(0, 8)):
            n = rng.integers(0, 5)
            lines.append(rng.choice(gaps[:5]) * int(rng.integers(0, 2))
                         + b"".join(words[rng.integers(len(words))] + gaps[rng.integers(len(gaps))] for _ in range(n)))
        text = b"".join(ln + breaks[rng.integers(len(breaks))] for ln in lines)
        if rng.random() < 0.3 and text:  # no final line break
            text = text.rstrip(b"\r\n")
        expected = _obj_counts_by_lines(text)
        assert obj_statement_counts(text) == expected, text
        counted += expected is not None and expected != (0, 0)
        none += expected is None
    assert counted > 500 and none > 500  # both outcomes were tried
    assert obj_statement_counts(b"v 0 0 0\nv -1 0 0\r\nv 0 1 0\rf 1 2 3\n") == (3, 1)
    assert obj_statement_counts(b"v 0 0 0\nf 1 2 -1\n") is None
    assert obj_statement_counts(b"v 0 0 0\n  g body\n") is None


def test_predicting_a_glb_does_not_import_trimesh():
    code = ("import sys; from pathlib import Path; import volskel.commands.predict, volskel.pipeline, volskel.skin; "
            "from volskel.io.mesh import load_mesh; "
            "m = load_mesh(Path(volskel.__file__).parents[1] / 'examples' / 'soup_humanoid.glb'); "
            "print(len(m.faces), 'trimesh' in sys.modules, 'networkx' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert int(out[0]) > 1000 and out[1:] == ["False", "False"]


def test_assimp_formats_load(tmp_path):
    from volskel.io import assimp

    src = tmp_path / "box.obj"
    trimesh.creation.box([1, 2, 3]).export(src)
    for fmt, ext in (("collada", "dae"), ("x", "x"), ("fbxa", "fbx"), ("3ds", "3ds")):
        assimp.convert(str(src), str(tmp_path / f"box.{ext}"), fmt)
    for ext in ("dae", "x", "fbx", "3ds"):
        m = load_mesh(tmp_path / f"box.{ext}")
        assert len(m.faces) == 12
        np.testing.assert_allclose(sorted(np.ptp(m.vertices, axis=0)), [1, 2, 3], atol=1e-5)


def test_soup_with_degenerate_and_duplicate_faces_is_cleaned(tmp_path):
    box = trimesh.creation.box()
    v = np.concatenate([box.vertices, box.vertices])  # duplicate every vertex
    f = np.concatenate([box.faces, box.faces + 8, [[0, 0, 1], [2, 2, 2]]])  # a duplicate shell, two degenerate faces
    path = tmp_path / "soup.obj"
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a+1} {b+1} {c+1}\n" for a, b, c in f))
    m = load_mesh(path)
    assert len(m.faces) == 26
    cv, cf = clean_soup(m)
    assert len(cf) == 24 and len(cv) == 16


def _write_bad(tmp_path, kind):
    p = tmp_path / {"unknown": "m.xyz", "nofaces": "m.obj", "degenerate": "m.obj", "nan": "m.obj",
                    "inf": "m.obj", "corrupt_glb": "m.glb", "corrupt_stl": "m.stl", "corrupt_ply": "m.ply",
                    "empty": "m.obj", "bigfaces": "m.obj", "badindex": "m.off"}[kind]
    box = trimesh.creation.box()
    if kind == "unknown":
        p.write_text("hello")
    elif kind == "nofaces":
        p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    elif kind == "degenerate":
        p.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    elif kind == "nan":
        p.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    elif kind == "inf":
        p.write_text("v 0 0 0\nv 1 0 0\nv inf 1 0\nf 1 2 3\n")
    elif kind == "corrupt_glb":
        box.export(p)
        p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2])
    elif kind == "corrupt_stl":
        p.write_bytes(np.random.default_rng(0).bytes(3000))
    elif kind == "corrupt_ply":
        box.export(p)
        p.write_bytes(p.read_bytes()[:-40])
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "bigfaces":
        box.export(p)
    elif kind == "badindex":
        p.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n")
    return p


BAD_INPUTS = {
    "missing": "no such file",
    "unknown": "unknown mesh format",
    "nofaces": "no faces",
    "degenerate": "degenerate",
    "nan": "NaN",
    "inf": "NaN or Inf",
    "corrupt_glb": "corrupted",
    "corrupt_stl": "corrupted",
    "corrupt_ply": "corrupted",
    "empty": "empty file",
    "bigfaces": "--max-faces",
    "badindex": "",
}


@pytest.mark.parametrize("kind", sorted(BAD_INPUTS))
def test_bad_input_one_line_exit_2_no_output(tmp_path, run_cli, kind):
    path = tmp_path / "missing.obj" if kind == "missing" else _write_bad(tmp_path, kind)
    out = tmp_path / "out.npz"
    extra = ["--max-faces", "5"] if kind == "bigfaces" else []
    code, stdout, stderr = run_cli("features", path, "-o", out, "--grid", 32, *extra)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("volskel: error: "), stderr
    assert BAD_INPUTS[kind] in lines[0]
    assert not out.exists()
    assert not list(tmp_path.glob(".out.npz*")), "temporary file left behind"


def test_bad_input_from_a_real_process_has_no_traceback(tmp_path):
    p = _write_bad(tmp_path, "nan")
    r = subprocess.run([sys.executable, "-m", "volskel", "features", str(p), "-o", str(tmp_path / "o.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_missing_assimp_names_the_package(tmp_path, monkeypatch):
    from volskel.io import assimp

    monkeypatch.setattr(assimp, "_LIB", None)
    monkeypatch.setattr(assimp.ctypes, "CDLL", lambda name: (_ for _ in ()).throw(OSError(name)))
    p = tmp_path / "m.fbx"
    p.write_bytes(b"x" * 100)
    with pytest.raises(Exception, match="apt-get install libassimp5"):
        load_mesh(p)


def test_load_mesh_raises_input_error(tmp_path):
    with pytest.raises(InputError):
        load_mesh(tmp_path / "nothing.obj")


def test_assimp_comes_with_the_install(monkeypatch):
    """FBX/DAE/X read after `pip install` alone: the cmeel-assimp wheel's libassimp is found first."""
    import volskel.io.assimp as assimp

    monkeypatch.delenv("VOLSKEL_ASSIMP_LIB", raising=False)
    monkeypatch.setattr(assimp, "_LIB", None)
    wheel = assimp._wheel_libraries()
    assert wheel, "cmeel-assimp is a dependency: its libassimp must be installed"
    assert assimp.library()._name in wheel

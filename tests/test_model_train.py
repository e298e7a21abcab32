"""The network, its loss, training (overfit, exact resume, 2-process gloo) and ONNX export."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from volskel.model.hourglass import NetConfig, SkeletonNet, masked_bce, parameter_count  # noqa: E402
from volskel.train.config import CONFIG_DIR  # noqa: E402


@pytest.fixture(scope="module")
def tiny_shards(tmp_path_factory):
    from volskel.data.shards import build_shards
    from volskel.data.synth.generate import generate_dataset

    root = tmp_path_factory.mktemp("train")
    generate_dataset(root / "synth", 3, seed=4, workers=1)
    build_shards(root / "synth", root / "shards", grid=16, augment=0, workers=1, shard_size=8)
    return root


def write_config(root: Path, steps=6, modules=2, model=None, **train):
    opts = {"lr": 0.003, "batch_size": 1, "steps": steps, "warmup_steps": 1, "val_every": 3,
            "checkpoint_minutes": 1000} | train
    cfg = root / "tiny.toml"
    cfg.write_text(f"""name = "tiny"
out = "{root / 'run'}"
[data]
train = ["{root / 'shards'}"]
val = ["{root / 'shards'}"]
[model]
grid = 16
modules = {modules}
""" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in (model or {}).items()) + "[train]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in opts.items()) + "\n")
    return cfg


def test_shapes_and_parameter_count():
    net = SkeletonNet(NetConfig(grid=88))
    assert 1.0e6 < parameter_count(net) < 1.2e6  # the paper's ~1.1 M
    small = SkeletonNet(NetConfig(grid=16, modules=3))
    outs = small(torch.zeros(2, 5, 16, 16, 16), torch.full((2,), 0.02))
    assert len(outs) == 3 and all(j.shape == (2, 1, 16, 16, 16) and b.shape == j.shape for j, b in outs)
    with pytest.raises(ValueError):
        SkeletonNet(NetConfig(grid=20))


def test_granularity_changes_the_output():
    torch.manual_seed(0)
    net = SkeletonNet(NetConfig(grid=16, modules=1)).eval()
    x = torch.randn(1, 5, 16, 16, 16)
    a, _ = net.predict(x, torch.tensor([0.0]))
    b, _ = net.predict(x, torch.tensor([1.0]))
    assert (a - b).abs().max() > 1e-4
    logged = SkeletonNet(NetConfig(grid=16, modules=1, granularity_encoding="log")).eval()
    a, _ = logged.predict(x, torch.tensor([0.01]))
    b, _ = logged.predict(x, torch.tensor([0.02]))
    assert (a - b).abs().max() > 1e-4
    off = SkeletonNet(NetConfig(grid=16, modules=1, use_granularity=False)).eval()
    a, _ = off.predict(x, torch.tensor([0.0]))
    b, _ = off.predict(x, torch.tensor([1.0]))
    assert torch.equal(a, b)


def test_loss_is_masked_and_normalized_per_shape():
    logits = torch.zeros(1, 1, 4, 4, 4)
    t = torch.zeros(1, 1, 4, 4, 4)
    m = torch.zeros(1, 1, 4, 4, 4)
    m[..., :2] = 1
    loss, per = masked_bce([(logits, logits)], t, t, m)
    assert float(loss) == pytest.approx(2 * np.log(2), rel=1e-6)  # joints + bones, each log 2 per voxel
    logits2 = logits.clone()
    logits2[..., 2:] = 50.0  # outside the mask: ignored
    assert float(masked_bce([(logits2, logits2)], t, t, m)[0]) == pytest.approx(float(loss))


def test_overfit_one_sample_lowers_the_loss(tiny_shards):
    from volskel.train.config import load_config
    from volskel.train.loop import Trainer

    # fp32: bf16 autocast on an AMX CPU is not bit-reproducible and, at this learning rate on one
    # sample, can overflow; the test is about the loop, not the precision
    cfg = load_config(str(write_config(tiny_shards, steps=30, modules=1, seed=1, amp="off")))
    cfg.out = str(tiny_shards / "overfit")
    t = Trainer(cfg, quiet=True)
    t.train_set.index = t.train_set.index[:1]  # one sample
    losses = t.train()
    assert losses[-1] < 0.7 * losses[0] and losses[-1] < min(losses[:5])
    assert (Path(cfg.out) / "best.pt").is_file() and (Path(cfg.out) / "log.csv").is_file()
    # every validation scores the skeletons extracted from the maps, per val folder
    import csv

    rows = [r for r in csv.DictReader(open(Path(cfg.out) / "log.csv")) if r["val_loss"]]
    assert len(rows) == 10
    for r in rows:
        cd, iou, joints = float(r["shards_cd_j2j"]), float(r["shards_iou"]), float(r["shards_joints"])
        assert 0 <= cd < 100 and 0 <= iou <= 100 and joints >= 1 and 0 <= float(r["shards_bad_bones"]) <= 100


def test_an_exported_run_extracts_as_its_validation_did(tiny_shards, run_cli):
    # a run's best.pt is chosen with the shipped model's extraction: the exported model carries it
    import json

    from volskel.model.checkpoint import save_checkpoint
    from volskel.model.runtime import Predictor, model_meta

    net = SkeletonNet(NetConfig(grid=24, modules=1))
    save_checkpoint(tiny_shards / "to-export.pt", model=net.state_dict(), net=net.cfg.to_dict())
    code, out, err = run_cli("export-onnx", tiny_shards / "to-export.pt", "-o", tiny_shards / "exported.onnx")
    assert code == 0, err
    meta = json.loads((tiny_shards / "exported.json").read_text())
    assert meta["extraction"] == model_meta()["extraction"] and meta["extraction"]["threshold"] > 0
    assert Predictor(str(tiny_shards / "exported.onnx")).extraction == model_meta()["extraction"]


def test_init_starts_from_other_weights_not_their_optimizer(tiny_shards):
    from volskel.errors import InputError
    from volskel.train.config import load_config
    from volskel.model.checkpoint import save_checkpoint
    from volskel.train.loop import Trainer

    cfg = load_config(str(write_config(tiny_shards, modules=1, amp="off")))
    torch.manual_seed(5)
    other = SkeletonNet(NetConfig(**(cfg.net.to_dict() | {"in_channels": 5})))
    save_checkpoint(tiny_shards / "other.pt", model=other.state_dict(), net=other.cfg.to_dict())
    cfg = load_config(str(write_config(tiny_shards, modules=1, amp="off", init=str(tiny_shards / "other.pt"))))
    cfg.out = str(tiny_shards / "init")
    t = Trainer(cfg, quiet=True)
    assert t.step == 0
    for k, v in other.state_dict().items():
        assert torch.equal(t.model.state_dict()[k], v), k
    # a new encoding of g is the one difference allowed: its bottleneck weights start at zero
    relog = load_config(str(write_config(tiny_shards, modules=1, amp="off", init=str(tiny_shards / "other.pt"))))
    relog.out, relog.net = str(tiny_shards / "init-log"), NetConfig(**(cfg.net.to_dict() | {"granularity_encoding": "log"}))
    mine = Trainer(relog, quiet=True).model.state_dict()
    for k, v in other.state_dict().items():
        if k.endswith("bottleneck.0.weight"):
            assert torch.equal(mine[k][:, :-4], v[:, :-4]) and not mine[k][:, -4:].any() and v[:, -4:].any(), k
        else:
            assert torch.equal(mine[k], v), k
    # so is the grid: the weights of a fully convolutional net fit any N³
    save_checkpoint(tiny_shards / "other24.pt", model=other.state_dict(), net=other.cfg.to_dict() | {"grid": 24})
    finer = load_config(str(write_config(tiny_shards, modules=1, amp="off", init=str(tiny_shards / "other24.pt"))))
    finer.out = str(tiny_shards / "init-24")
    mine = Trainer(finer, quiet=True).model.state_dict()
    assert all(torch.equal(mine[k], v) for k, v in other.state_dict().items())
    wider = load_config(str(write_config(tiny_shards, modules=2, amp="off", init=str(tiny_shards / "other.pt"))))
    wider.out = str(tiny_shards / "init2")
    with pytest.raises(ValueError, match="network"):
        Trainer(wider, quiet=True)
    # a shorter stack takes the other's stem and first modules (a detail network from the coarse one)
    two = SkeletonNet(NetConfig(**(cfg.net.to_dict() | {"in_channels": 5, "modules": 2})))
    save_checkpoint(tiny_shards / "two.pt", model=two.state_dict(), net=two.cfg.to_dict())
    shorter = load_config(str(write_config(tiny_shards, modules=1, amp="off", init=str(tiny_shards / "two.pt"))))
    shorter.out = str(tiny_shards / "init-short")
    mine = Trainer(shorter, quiet=True).model.state_dict()
    assert set(mine) < set(two.state_dict()) and any(k.startswith("hourglasses.1.") for k in two.state_dict())
    assert all(torch.equal(v, two.state_dict()[k]) for k, v in mine.items())
    assert load_config(str(write_config(tiny_shards, init="shipped"))).init.endswith("weights/model.pt")
    # the shipped detail stage (an .onnx alone) starts a run: its weights, at this run's grid
    detail = load_config(str(write_config(tiny_shards, init="shipped-detail",
                                          model={"norm": "none", "granularity_encoding": "log"})))
    assert detail.init.endswith("weights/detail.onnx")
    detail.out = str(tiny_shards / "init-detail")
    from volskel.model.checkpoint import load_state

    shipped = load_state(detail.init)["model"]
    assert all(torch.equal(v, shipped[k]) for k, v in Trainer(detail, quiet=True).model.state_dict().items())
    missing = load_config(str(write_config(tiny_shards, modules=1, init="runs/no-such-run/checkpoint.pt")))
    missing.out = str(tiny_shards / "init3")
    with pytest.raises(InputError, match="no such model to start from: runs/no-such-run"):
        Trainer(missing, quiet=True)
    with pytest.raises(InputError, match="unknown"):
        load_config(str(write_config(tiny_shards, inits="shipped")))


def test_train_init_option_overrides_the_configs_starting_weights(tiny_shards, run_cli):
    from volskel.model.checkpoint import load_model, save_checkpoint

    cfg = write_config(tiny_shards, steps=1, modules=1, amp="off", val_every=1000)
    torch.manual_seed(7)
    other = SkeletonNet(NetConfig(grid=16, modules=1))
    save_checkpoint(tiny_shards / "start.pt", model=other.state_dict(), net=other.cfg.to_dict())
    code, out, err = run_cli("train", cfg, "--init", tiny_shards / "start.pt", "--out", tiny_shards / "from-start")
    assert code == 0, err
    trained = load_model(tiny_shards / "from-start" / "checkpoint.pt").state_dict()
    # one step of Adam at lr 0.003 from those weights: every tensor within a few lr of its start
    assert max((trained[k] - v).abs().max().item() for k, v in other.state_dict().items()) < 0.02
    code, _, err = run_cli("train", cfg, "--out", tiny_shards / "from-config")  # the config's own start
    assert code == 0, err
    fresh = load_model(tiny_shards / "from-config" / "checkpoint.pt").state_dict()
    assert max((fresh[k] - v).abs().max().item() for k, v in other.state_dict().items()) > 0.1
    code, _, err = run_cli("train", cfg, "--init", "runs/no-such-run/best.pt", "--out", tiny_shards / "none")
    assert code == 2 and "no such model to start from" in err and len(err.strip().splitlines()) == 1


def test_skeleton_scores_of_perfect_maps_are_perfect(tiny_shards):
    """The validation scorer on a stand-in model that returns the targets: the reference comes back."""
    import torch

    from volskel.data.shards import ShardReader
    from volskel.train.validate import skeleton_scores

    reader = ShardReader(tiny_shards / "shards")

    class Oracle:  # the targets of the sample being scored, in the order skeleton_scores reads them
        i = 0

        def predict(self, x, g):
            s = reader.read(self.i)
            self.i += 1
            return torch.from_numpy(s["joints"])[None, None], torch.from_numpy(s["bones"])[None, None]

    from volskel.skeleton import ExtractionSettings

    sc = skeleton_scores(Oracle(), tiny_shards / "shards", 3, "cpu",
                         settings=ExtractionSettings(sigma=8.0, threshold=0.2, symmetrize=False))
    voxel = 100 * float(reader.read(0)["voxel_size"])  # % of the size: 16³ voxels are coarse
    assert sc["n"] == 3 and sc["cd_j2j"] < 0.8 * voxel and sc["mr_ref"] > 60, (sc, voxel)


def test_resume_reproduces_the_next_step(tiny_shards):
    from volskel.train.config import load_config
    from volskel.train.loop import Trainer

    # fp32: AMX bf16 kernels give run-to-run differences in the 4th digit, so only fp32 runs can
    # be compared exactly (a bf16 resume is as exact as a bf16 run is reproducible)
    cfg = load_config(str(write_config(tiny_shards, steps=5, seed=2, amp="off")))
    cfg.out = str(tiny_shards / "full")
    full = Trainer(cfg, quiet=True).train()
    cfg.out = str(tiny_shards / "split")
    first = Trainer(cfg, quiet=True).train(max_steps=3)
    rest = Trainer(cfg, resume=True, quiet=True).train()
    assert len(first) == 3 and len(rest) == 2
    np.testing.assert_allclose(first + rest, full, rtol=1e-6)


def test_anchor_holds_a_fine_tune_near_its_start_and_resumes_exactly(tiny_shards):
    from volskel.errors import InputError
    from volskel.model.checkpoint import save_checkpoint
    from volskel.train.config import load_config
    from volskel.train.loop import Trainer

    base = load_config(str(write_config(tiny_shards, modules=1, amp="off")))
    torch.manual_seed(7)
    start = SkeletonNet(NetConfig(**(base.net.to_dict() | {"in_channels": 5})))
    save_checkpoint(tiny_shards / "start-anchor.pt", model=start.state_dict(), net=start.cfg.to_dict())

    def drift(anchor: float, out: str) -> float:
        cfg = load_config(str(write_config(tiny_shards, modules=1, amp="off", seed=3, anchor=anchor,
                                           init=str(tiny_shards / "start-anchor.pt"))))
        cfg.out = str(tiny_shards / out)
        t = Trainer(cfg, quiet=True)
        t.train()
        return sum(float((p.detach() - start.state_dict()[k]).norm() ** 2) for k, p in t.model.named_parameters()) ** 0.5

    free, held = drift(0.0, "anchor-off"), drift(100.0, "anchor-on")  # lr 0.003 x 100: 30% back a step
    assert free > 0 and held < 0.6 * free
    # a resume pulls toward the start's weights, not the checkpoint's
    cfg = load_config(str(write_config(tiny_shards, steps=5, modules=1, seed=2, amp="off", anchor=100.0,
                                       init=str(tiny_shards / "start-anchor.pt"))))
    cfg.out = str(tiny_shards / "anchor-full")
    full = Trainer(cfg, quiet=True).train()
    cfg.out = str(tiny_shards / "anchor-split")
    first = Trainer(cfg, quiet=True).train(max_steps=3)
    rest = Trainer(cfg, resume=True, quiet=True).train()
    np.testing.assert_allclose(first + rest, full, rtol=1e-6)
    with pytest.raises(InputError, match="no init"):
        Trainer(load_config(str(write_config(tiny_shards, anchor=1.0))), quiet=True)


def test_onnx_gives_its_weights_back(tmp_path):
    """A run can start from a shipped .onnx that has no .pt (the detail stage): a norm-free net's
    graph initializers are its state dict; a normed one's are folded, and that is refused."""
    from volskel.errors import InputError
    from volskel.model.checkpoint import load_model, load_state
    from volskel.model.export import export_onnx

    torch.manual_seed(4)
    net = SkeletonNet(NetConfig(grid=16, modules=2, norm="none")).eval()
    with torch.no_grad():  # as trained weights are: no two tensors equal (fresh zero inits would merge)
        for p in net.parameters():
            p.normal_(0, 0.1)
    export_onnx(net, tmp_path / "m.onnx")
    back = load_state(tmp_path / "m.onnx")
    assert back["net"] == net.cfg.to_dict() and back["model"].keys() == net.state_dict().keys()
    assert all(torch.equal(back["model"][k], v) for k, v in net.state_dict().items())
    x, g = torch.rand(1, 5, 16, 16, 16), torch.tensor([0.03])
    with torch.no_grad():
        assert torch.equal(load_model(tmp_path / "m.onnx")(x, g)[-1][0], net(x, g)[-1][0])
    export_onnx(SkeletonNet(NetConfig(grid=16, modules=1, norm="group")).eval(), tmp_path / "g.onnx")
    with pytest.raises(InputError, match="PyTorch checkpoint"):
        load_state(tmp_path / "g.onnx")


def test_onnx_matches_torch(tiny_shards, tmp_path):
    pytest.importorskip("onnx")
    from volskel.model.export import export_onnx
    from volskel.model.runtime import Predictor

    torch.manual_seed(3)
    net = SkeletonNet(NetConfig(grid=16, modules=2)).eval()
    ckpt = tmp_path / "m.pt"
    torch.save({"model": net.state_dict(), "net": net.cfg.to_dict()}, ckpt)
    export_onnx(net, tmp_path / "m.onnx")
    feats = np.random.default_rng(0).normal(size=(5, 16, 16, 16)).astype(np.float32)
    j1, b1 = Predictor(tmp_path / "m.onnx", backend="onnx").predict(feats, 0.03)
    from volskel.model.inputs import network_input

    with torch.no_grad():
        j2, b2 = net.predict(torch.from_numpy(network_input(feats))[None], torch.tensor([0.03]))
    assert np.abs(j1 - j2[0, 0].numpy()).max() < 1e-3 and np.abs(b1 - b2[0, 0].numpy()).max() < 1e-3
    # the bf16 torch runtime stays within bf16 rounding of fp32; 'auto' takes onnxruntime for one
    # mesh, the .pt twin for a batch on an AMX-BF16 CPU (here: whenever this machine has one), else
    # OpenVINO for a batch when installed (fp32 like onnxruntime: the same maps to rounding)
    from volskel.model.runtime import auto_backend, cpu_has_amx_bf16, openvino_available

    batch_fp32 = "openvino" if openvino_available() else "onnx"
    assert Predictor(tmp_path / "m.onnx").backend == "onnx"
    auto = Predictor(tmp_path / "m.onnx", meshes=20, threads=2)
    assert (auto.backend, auto.path) == (("torch", ckpt) if cpu_has_amx_bf16() else (batch_fp32, tmp_path / "m.onnx"))
    assert Predictor(tmp_path / "m.onnx", meshes=2, threads=1).backend == batch_fp32
    ckpt.rename(tmp_path / "away.pt")  # no torch twin: a batch on an AMX CPU takes OpenVINO or onnxruntime
    assert Predictor(tmp_path / "m.onnx", meshes=20, threads=2).backend == batch_fp32
    (tmp_path / "away.pt").rename(ckpt)
    j3, _ = Predictor(tmp_path / "m.onnx", backend="torch").predict(feats, 0.03)
    assert np.abs(j3 - j1).max() < 2e-2
    if openvino_available():
        j4, b4 = Predictor(tmp_path / "m.onnx", backend="openvino").predict(feats, 0.03)
        assert np.abs(j4 - j1).max() < 1e-5 and np.abs(b4 - b1).max() < 1e-5
    # the rule: torch only with AMX and enough meshes to pay for importing it; OpenVINO, if
    # installed, once its faster passes pay for its slower start; else onnxruntime
    assert [auto_backend(n, True, True, 2, False) for n in (1, 5, 6, 50)] == ["onnx", "onnx", "torch", "torch"]
    assert [auto_backend(n, True, True, 2, True) for n in (1, 2, 3, 5, 6)] == ["onnx", "onnx", "openvino", "openvino",
                                                                            "torch"]
    assert auto_backend(50, True, False, 2, False) == auto_backend(50, False, True, 2, False) == "onnx"
    assert auto_backend(50, True, False, 2, True) == "openvino"
    # a --jobs worker with one core saves twice as much a mesh: torch pays from 3 meshes, OpenVINO from 2
    assert [auto_backend(n, True, True, 1, False) for n in (2, 3, 10)] == ["onnx", "torch", "torch"]
    assert [auto_backend(n, False, False, 1, True) for n in (1, 2)] == ["onnx", "openvino"]


def test_two_process_gloo_training(tiny_shards):
    cfg = write_config(tiny_shards, steps=2, batch_size=1)
    env = os.environ | {"OMP_NUM_THREADS": "1"}
    with socket.socket() as s:  # a free port: a fixed one may be taken (EADDRINUSE fails the run)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port", str(port),
                        "-m", "volskel", "train", str(cfg), "--out", str(tiny_shards / "ddp"), "--device", "cpu"],
                       capture_output=True, text=True, env=env, timeout=300)
    errors = [line for line in r.stderr.splitlines() if "volskel: error" in line or "Error:" in line]
    assert r.returncode == 0, "\n".join(errors[:10]) + "\n" + r.stderr[-1500:]
    assert "done at step 2" in r.stdout
    assert (tiny_shards / "ddp" / "checkpoint.pt").is_file()


def test_inference_forward_gives_one_sample_what_forward_gives_it():
    """A single CPU sample runs as a batch of two (torch's slow batch-1 3D convolutions): the same
    maps as forward's, one sample back, each module's; a batch of two runs as it is."""
    torch.manual_seed(0)
    net = SkeletonNet(NetConfig(grid=16, modules=2)).eval()
    x, g = torch.randn(1, 5, 16, 16, 16), torch.tensor([0.03])
    with torch.no_grad():
        want, got = net(x, g), net.inference_forward(x, g)
        assert len(got) == len(want) == 2
        for (jw, bw), (jg, bg) in zip(want, got):
            assert jg.shape == jw.shape == (1, 1, 16, 16, 16)
            assert torch.allclose(jg, jw, atol=1e-5) and torch.allclose(bg, bw, atol=1e-5)
        x2, g2 = torch.randn(2, 5, 16, 16, 16), torch.tensor([0.01, 0.05])
        both = net.inference_forward(x2, g2)[-1][0]
        assert both.shape[0] == 2
        assert torch.allclose(both[1:], net(x2[1:], g2[1:])[-1][0], atol=1e-5)  # the second is its own


def test_validation_loss_in_batches_is_the_mean_over_samples(tiny_shards):
    """validate() runs the val set in batches (an odd last one included); its loss is the mean of
    each sample's own loss, as one at a time gave."""
    from volskel.train.config import load_config
    from volskel.train.loop import Trainer

    cfg = load_config(str(write_config(tiny_shards, modules=2, amp="off", batch_size=2, val_limit=3)))
    cfg.out = str(tiny_shards / "val-batches")
    t = Trainer(cfg, quiet=True)
    n = min(len(t.val_set), 3)
    assert n == 3  # two batches: of 2 and of 1
    losses, modules = [], []
    with torch.no_grad():
        t.model.eval()
        for i in range(n):
            x, g, m, j, bo = t._batch_to({k: v[None] for k, v in t.val_set[i].items()})
            loss, per = masked_bce(t.model(x, g), j, bo, m)
            losses.append(float(loss))
            modules.append(per)
    total, per = t.validate()
    assert abs(total - np.mean(losses)) < 1e-5 * max(1.0, abs(total))
    assert np.allclose(per, np.mean(modules, axis=0), rtol=1e-5)


def test_log_encoding_gives_each_doubling_of_granularity_one_unit():
    from volskel.model.hourglass import encode_granularity

    g = torch.tensor([0.005, 0.01, 0.02, 0.04, 0.08])
    np.testing.assert_allclose(encode_granularity(g, "log").numpy(), [-2, -1, 0, 1, 2], atol=1e-6)
    assert torch.equal(encode_granularity(g, "raw"), g)
    with pytest.raises(ValueError, match="granularity_encoding"):
        NetConfig(granularity_encoding="sqrt")


SHIPPED_CONFIGS = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))


@pytest.mark.parametrize("name", SHIPPED_CONFIGS)
def test_shipped_configs_load(name):
    from volskel.train.config import load_config

    assert {"paper-88", "cpu-48", "cpu-48-thickness"} <= set(SHIPPED_CONFIGS)
    cfg = load_config(name)
    assert cfg.net.grid in ((32,) if name.startswith("detail-") else (48, 64, 88)) and cfg.train and cfg.val
    expected = {"ablation-full": (4, None, True), "ablation-1-module": (1, None, True), "ablation-2-modules": (2, None, True),
                "ablation-sdf-only": (4, [0], True), "ablation-no-granularity": (4, None, False),
                "ablation-full-seed1": (4, None, True)}
    # the granularity fine-tune, the runs from model v2 and the width pair read log2(g / 0.02);
    # the recipes that reproduce model v1 read raw g
    log_g = name.startswith(("cpu-48-", "cmp-", "cpu-64", "detail-"))
    assert cfg.net.granularity_encoding == ("log" if log_g else "raw")
    if name == "detail-32":  # the detail stage: cubes only, a shorter stack from the shipped model
        assert (cfg.net.modules, cfg.init.endswith("weights/model.pt")) == (2, True)
        assert all("/detail-" in d for d in cfg.train + cfg.val)
    if name in ("cpu-48-humans", "cpu-48-v3", "cpu-48-v3-mix"):  # v3's coarse runs: the humans' levels and every set's posed copies
        assert {"humans-48-train", "humans-48-train_posed", "zeroad-48-train_posed"} <= {d.rsplit("/", 1)[1] for d in cfg.train}
    if name == "cpu-48-v3":  # the second weighs STK up against what the first forgot there
        first = load_config("cpu-48-humans")
        share = {c.name: dict(zip((d.rsplit("/", 1)[1] for d in c.train), c.repeat))["stk-48-train"] for c in (first, cfg)}
        assert share["cpu-48-v3"] > share["cpu-48-humans"] and cfg.lr < first.lr
    if name == "cmp-width-12":  # the equal-time pair: the same recipe, wider, fewer steps
        narrow = load_config("cmp-width-8")
        assert (narrow.net.widths, cfg.net.widths) == ([8, 16, 24, 36], [12, 24, 36, 54])
        assert (narrow.train, narrow.repeat, narrow.val, narrow.init) == (cfg.train, cfg.repeat, cfg.val, cfg.init)
        assert cfg.init is None and 1.2 < narrow.steps / cfg.steps < 1.6  # their measured step-time ratio
    if name.startswith("cmp-grid-"):  # the equal-time pair: one recipe, two grids
        assert cfg.net.grid == int(name.rsplit("-", 1)[1]) and cfg.init.endswith("runs/model-v2.pt")
        assert all(f"-{cfg.net.grid}-" in d for d in cfg.train + cfg.val)
    if name.startswith("cpu-64"):  # the chosen grid: continued from its equal-time run, then long; or from v2
        start = {"cpu-64": "runs/cmp-grid-64-final.pt", "cpu-64-long": "runs/cpu-64-final.pt",
                 "cpu-64-stk": "volskel/weights/model.pt"}[name]
        assert cfg.net.grid == 64 and cfg.init.endswith(start)
        assert all("-64-" in d for d in cfg.train + cfg.val)
    if name == "cpu-48-stk":  # the shipped model at its own grid, STK rigs in the mix
        assert cfg.net.grid == 48 and cfg.init.endswith("volskel/weights/model.pt")
        assert all("-48-" in d for d in cfg.train + cfg.val) and any("stk" in d for d in cfg.train)
    if name in expected:
        assert (cfg.net.modules, cfg.channels, cfg.net.use_granularity) == expected[name]
    if name.startswith("ablation-"):  # each ablation is the full network's recipe with one change
        import dataclasses

        full = load_config("ablation-full")
        # the seed replicate changes only the seed: the yardstick of the others' differences
        assert cfg.seed == (1 if name == "ablation-full-seed1" else 0)
        same = {f.name for f in dataclasses.fields(cfg)} - {"name", "out", "net", "channels", "seed"}
        assert {k: getattr(cfg, k) for k in same} == {k: getattr(full, k) for k in same}
        assert dataclasses.replace(cfg.net, modules=4, use_granularity=True, in_channels=5) == full.net


def test_bad_config_is_a_clean_error(tmp_path):
    from volskel.errors import InputError
    from volskel.train.config import load_config

    p = tmp_path / "bad.toml"
    p.write_text("[data]\ntrain = []\nval = []\n[train]\nlearning_rate = 1\n")
    with pytest.raises(InputError, match="unknown"):
        load_config(str(p))
    with pytest.raises(InputError, match="no such config"):
        load_config("nope")


def test_bf16_hardware_is_read_from_the_cpu_flags(tmp_path):
    """AMX-BF16 (Intel) and AVX512-BF16 (AMD Zen 4, Intel Cooper Lake) multiply bf16 in hardware:
    training's amp "auto" takes bf16 on both, prediction on torch only with AMX; an AVX2 or plain
    AVX-512 CPU has neither, and a flag that only starts with the name is not it."""
    from volskel.model.runtime import cpu_has_amx_bf16, cpu_has_bf16

    def cpu(flags: str) -> tuple[bool, bool]:
        path = tmp_path / f"cpuinfo-{len(list(tmp_path.iterdir()))}"
        path.write_text(f"processor\t: 0\nmodel name\t: x\nflags\t\t: fpu sse2 {flags}\n\n")
        return cpu_has_bf16(str(path)), cpu_has_amx_bf16(str(path))

    assert cpu("avx2 avx512f avx512_bf16 avx512_vnni") == (True, False)
    assert cpu("avx2 amx_tile amx_bf16 amx_int8") == (True, True)
    assert cpu("avx2 fma") == cpu("avx2 avx512f avx512_vnni avx512_fp16") == cpu("avx512_bf16x") == (False, False)
    assert not cpu_has_bf16(str(tmp_path / "missing"))

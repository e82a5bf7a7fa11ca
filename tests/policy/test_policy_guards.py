"""The guards of the trained-policy path: a checkpoint records its spec's hash and `symrl.policy.load`
refuses another spec (``--allow-spec-change`` lets it), a config.json naming another task or method,
``--checkpoint best`` before any evaluation, bad ``--onnx`` / ``--video`` paths and missing packages
(one line, exit 2, before the checkpoint is read), an export without third-party warnings, the
A1 video showing the robot, and the GIF's frame subsampling.

The path and package checks run on a run folder that does not exist: they must fail before it is
read. The rest trains toy-reach (`sym`, 1 iteration, 32 envs) once for the module.
"""

import hashlib
import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import symrl.policy
from symrl.cli import main
from symrl.policy import PolicyError
from symrl.symmetry import load_spec, spec_hash, standalone_text
from symrl.train.checkpoint import BEST, CHECKPOINT, read_checkpoint, save_checkpoint

TRAIN = ["train", "toy-reach", "--method", "sym", "--iterations", "1", "--num-envs", "32", "--no-progress"]


# --- the spec hash -----------------------------------------------------------------------------------

def _canonical_toy_reach(target_flip=(1,)) -> str:
    """toy-reach's canonical content, written out from tasks/toy-reach.toml and tasks/robots/toy-arms.toml by
    hand: joints [name, side, F, P], blocks [name, dim, kind, joint-indexed, flip, flip_period, to]."""
    joints = [["left_shoulder", "L", -1, 2], ["left_elbow", "L", -1, 3], ["right_shoulder", "R", -1, 0],
              ["right_elbow", "R", -1, 1]]
    obs = [["q", 4, "intrinsic", True, [], None, 0], ["qdot", 4, "intrinsic", True, [], None, 1],
           ["target_l", 2, "extrinsic", False, list(target_flip), None, 3],
           ["target_r", 2, "extrinsic", False, list(target_flip), None, 2],
           ["tip_l", 2, "intrinsic", False, [1], None, 5], ["tip_r", 2, "intrinsic", False, [1], None, 4]]
    return json.dumps({"mode": "symmetric", "side_onehot": True, "joints": joints, "obs": obs},
                      separators=(",", ":"))


def _changed_flip_text() -> str:
    """toy-reach written standalone with both target blocks' flip changed from [1] to [0]: same shapes."""
    text = standalone_text("toy-reach")
    out, n = [], 0
    for line in text.splitlines(keepends=True):
        if line.startswith("flip = [1]") and n < 2 and any("target_" in x for x in out[-4:]):
            line, n = line.replace("flip = [1]", "flip = [0]", 1), n + 1
        out.append(line)
    assert n == 2
    return "".join(out)


def test_spec_hash_is_the_sha256_of_the_canonical_content_and_ignores_the_files_formatting(tmp_path):
    spec = load_spec("toy-reach", warn=False)
    assert spec_hash(spec) == hashlib.sha256(_canonical_toy_reach().encode()).hexdigest()
    # written standalone (no robot file), with comments, blank lines and other whitespace: the same hash
    text = standalone_text("toy-reach")
    (tmp_path / "a.toml").write_text("# a comment\n\n" + text.replace(" = ", "   =   ").replace("\n[", "\n\n  [")
                                     + "\n# end\n")
    assert spec_hash(load_spec(tmp_path / "a.toml", warn=False)) == spec_hash(spec)
    # one flip changed: another hash, the hand-written reference's
    (tmp_path / "b.toml").write_text(_changed_flip_text())
    changed = load_spec(tmp_path / "b.toml", warn=False)
    assert changed.obs_dim == spec.obs_dim and changed.act_dim == spec.act_dim
    assert spec_hash(changed) == hashlib.sha256(_canonical_toy_reach(target_flip=(0,)).encode()).hexdigest()
    assert spec_hash(changed) != spec_hash(spec)


# --- bad output paths and missing packages: before the run is read ------------------------------------

def _one_line(capsys) -> str:
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0].removeprefix("error: ")


def _bad_paths(tmp_path):
    (tmp_path / "folder.onnx").mkdir()
    (tmp_path / "folder.gif").mkdir()
    (tmp_path / "afile").write_text("x")
    return tmp_path


@pytest.mark.parametrize("command,flag,name,words", [
    ("export", "--onnx", "pi.json", "the file must end in .onnx"),
    ("export", "--onnx", "folder.onnx", "is a folder"),
    ("export", "--onnx", "afile/pi.onnx", "afile is a file, not a folder"),
    ("export", "--onnx", "afile/deeper/pi.onnx", "afile is a file, not a folder"),
    ("export", "--onnx", "/proc/pi.onnx", "cannot write in /proc"),
    ("eval", "--video", "ep.avi", "the file must end in .gif or .mp4 or .png"),
    ("eval", "--video", "folder.gif", "is a folder"),
    ("eval", "--video", "afile/ep.gif", "afile is a file, not a folder"),
    ("eval", "--video", "/proc/ep.png", "cannot write in /proc"),
])
def test_a_bad_output_path_is_refused_before_loading(tmp_path, capsys, command, flag, name, words):
    if name.startswith("/proc") and not Path("/proc/self").exists():
        pytest.skip("no /proc")
    path = name if name.startswith("/") else str(_bad_paths(tmp_path) / name)
    assert main([command, str(tmp_path / "no-run"), flag, path]) == 2
    line = _one_line(capsys)
    assert line.startswith(f"symrl {command}: {flag} {path}: ") and words in line, line  # not "no such run folder"


@pytest.mark.parametrize("argv,module,words", [
    (["export", "--onnx", "{d}/pi.onnx"], "jax2onnx", "symrl export: --onnx {d}/pi.onnx: needs jax2onnx"),
    (["export", "--onnx", "{d}/pi.onnx", "--check"], "onnxruntime",
     "symrl export: --onnx {d}/pi.onnx: needs onnxruntime"),  # jax2onnx imports it: needed without --check too
    (["eval", "--video", "{d}/ep.mp4"], "imageio_ffmpeg",
     "symrl eval: --video {d}/ep.mp4: writing .mp4 needs imageio imageio-ffmpeg"),
    (["eval", "--video", "{d}/ep.mp4"], "imageio.v3", "writing .mp4 needs imageio imageio-ffmpeg"),
])
def test_a_missing_package_is_one_line_before_loading(tmp_path, capsys, monkeypatch, argv, module, words):
    monkeypatch.setitem(sys.modules, module, None)  # `import module` raises ImportError, as when not installed
    cmd, *rest = [a.format(d=tmp_path) for a in argv]
    assert main([cmd, str(tmp_path / "no-run"), *rest]) == 2
    line = _one_line(capsys)
    assert words.format(d=tmp_path) in line, line


# --- the GIF's frames ---------------------------------------------------------------------------------

@pytest.mark.parametrize("n,fps,stride,duration_ms", [
    (1001, 50.0, 2, 40),       # the A1: 20 ms control steps -> every 2nd frame, 40 ms each (25 fps)
    (51, 20.0, 1, 50),         # toy-reach: 50 ms steps, all kept
    (11, 25.0, 1, 40),         # exactly the cap
    (10, 1 / 0.015, 3, 50),    # 15 ms steps: every 3rd, 45 ms rounded to GIF's 10 ms
    (9, 100.0, 4, 40),         # 10 ms steps: every 4th
    (7, 30.0, 2, 70),          # 33.3 ms steps: every 2nd, 66.7 ms -> 70 ms
])
def test_gif_frames_keep_every_kth_frame_in_real_time(n, fps, stride, duration_ms):
    from symrl.policy.evaluate import gif_frames, gif_stride

    keep, duration = gif_frames(n, fps)
    assert keep == list(range(0, n, stride)) and duration == duration_ms and gif_stride(fps) == stride
    assert fps / stride <= 25.0 + 1e-9
    # what `symrl eval` renders, every stride-th frame at fps / stride: all kept, the same duration
    assert gif_frames(len(keep), fps / stride) == (list(range(len(keep))), duration_ms)


def test_a_gif_of_50_fps_frames_is_written_at_25_fps(tmp_path):
    from PIL import Image

    from symrl.policy.evaluate import write_video

    frames = [np.full((8, 8, 3), 20 * i, np.uint8) for i in range(10)]
    write_video(tmp_path / "sub" / "a.gif", frames, fps=50.0)  # the missing folder is created
    with Image.open(tmp_path / "sub" / "a.gif") as im:
        assert im.n_frames == 5
        shown = []
        for k in range(im.n_frames):
            im.seek(k)
            assert im.info["duration"] == 40
            shown.append(int(np.asarray(im.convert("RGB"))[0, 0, 0]))
    assert shown == [0, 40, 80, 120, 160]  # frames 0, 2, 4, 6, 8


# --- a trained run ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sym") / "run"
    assert main([*TRAIN, "--out", str(out)]) == 0
    return out


def _copy_run(run: Path, dst: Path, meta_edit=None, best=False) -> Path:
    """`run`'s checkpoint (and config.json) in `dst`, its meta passed through `meta_edit`."""
    dst.mkdir(parents=True, exist_ok=True)
    payload = read_checkpoint(run / CHECKPOINT)
    meta = payload["meta"] if meta_edit is None else meta_edit(dict(payload["meta"]))
    save_checkpoint(dst / CHECKPOINT, payload["state"], meta)
    (dst / "config.json").write_text((run / "config.json").read_text())
    if best:
        (dst / BEST).write_bytes((run / BEST).read_bytes())
    return dst


@pytest.mark.slow
def test_the_checkpoint_records_the_spec_hash_and_load_refuses_a_changed_spec(run, tmp_path):
    meta = read_checkpoint(run / CHECKPOINT)["meta"]
    shipped = hashlib.sha256(_canonical_toy_reach().encode()).hexdigest()
    assert meta["spec_hash"] == shipped == json.loads((run / "config.json").read_text())["spec_hash"]
    assert read_checkpoint(run / BEST)["meta"]["spec_hash"] == shipped
    (tmp_path / "toy-reach.toml").write_text(_changed_flip_text())
    changed = load_spec(tmp_path / "toy-reach.toml", warn=False)
    with pytest.raises(PolicyError) as e:
        symrl.policy.load(run, spec=changed)
    msg = str(e.value)
    assert "\n" not in msg and msg == (
        f"{run / CHECKPOINT}: trained on a different toy-reach spec (hash {shipped[:12]}…, now "
        f"{spec_hash(changed)[:12]}… in {changed.path}); pass --allow-spec-change to load it anyway")
    pi = symrl.policy.load(run, spec=changed, allow_spec_change=True)
    assert pi.spec is changed and pi.iteration == 1
    # a checkpoint written before hashes were recorded loads as before
    old = _copy_run(run, tmp_path / "old", lambda m: {k: v for k, v in m.items() if k != "spec_hash"})
    assert symrl.policy.load(old, spec=changed).iteration == 1


@pytest.mark.slow
def test_eval_and_export_refuse_another_spec_hash_unless_allowed(run, tmp_path, capsys):
    other = _copy_run(run, tmp_path / "other", lambda m: {**m, "spec_hash": "0123456789ab" + "0" * 52})
    onnx = tmp_path / "pi.onnx"
    for argv in (["eval", str(other), "--episodes", "2"], ["export", str(other), "--onnx", str(onnx)],
                 ["sim2sim", str(other)]):
        assert main(argv) == 2
        line = _one_line(capsys)
        assert line.startswith(f"symrl {argv[0]}: {other / CHECKPOINT}: trained on a different toy-reach spec "
                               f"(hash 0123456789ab…, now ") and "pass --allow-spec-change" in line, line
    assert not onnx.exists()
    assert main(["eval", str(other), "--episodes", "2", "--allow-spec-change"]) == 0
    assert "return" in capsys.readouterr().out
    pytest.importorskip("jax2onnx")
    assert main(["export", str(other), "--onnx", str(onnx), "--allow-spec-change"]) == 0 and onnx.exists()
    # allowed, sim2sim loads and exports it, and stops only where toy-reach's sidecar describes no quantities
    assert main(["sim2sim", str(other), "--allow-spec-change"]) == 2
    assert "has no quantity sim2sim can compute" in _one_line(capsys)


@pytest.mark.slow
def test_audit_policy_refuses_another_spec_unless_allowed(run, tmp_path, capsys):
    spec_file = tmp_path / "toy-reach.toml"
    spec_file.write_text(_changed_flip_text())
    ckpt = run / CHECKPOINT
    argv = ["audit", str(spec_file), "--samples", "16", "--policy", str(ckpt)]
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.startswith(f"symrl audit: {ckpt}: trained on a different toy-reach spec") and \
        "--allow-spec-change" in line, line
    # allowed, the audit runs (the changed flips are not the env's symmetry: it may fail, exit 1, not 2)
    assert main([*argv, "--allow-spec-change", "--json"]) in (0, 1)
    assert json.loads(capsys.readouterr().out)[0]["rollout"]["samples"] == 16


@pytest.mark.slow
@pytest.mark.parametrize("key,value", [("task", "toy-reach-asym"), ("method", "ppo")])
def test_a_config_json_naming_another_task_or_method_is_one_line(run, tmp_path, capsys, key, value):
    d = _copy_run(run, tmp_path / "edited")
    cfg = json.loads((d / "config.json").read_text())
    (d / "config.json").write_text(json.dumps({**cfg, key: value}))
    assert main(["eval", str(d), "--episodes", "2"]) == 2
    want = "toy-reach" if key == "task" else "sym"
    line = _one_line(capsys)
    assert line.startswith(f"symrl eval: {d / 'config.json'} names {key} {value!r}, but {CHECKPOINT} beside it "
                           f"was trained with {key} {want!r}"), line


@pytest.mark.slow
def test_checkpoint_best_before_any_evaluation_says_use_last(run, tmp_path, capsys):
    d = _copy_run(run, tmp_path / "stopped")  # checkpoint.msgpack only, as a run stopped early leaves it
    assert main(["eval", str(d), "--checkpoint", "best"]) == 2
    line = _one_line(capsys)
    assert line == (f"symrl eval: {d}: no best.msgpack: the run stopped before its first evaluation (which writes "
                    f"it); use --checkpoint last for its checkpoint.msgpack"), line


@pytest.mark.slow
def test_a_clean_export_logs_no_warnings_and_creates_missing_folders(run, tmp_path, capfd, caplog):
    pytest.importorskip("jax2onnx")
    pytest.importorskip("onnxruntime")
    caplog.set_level(logging.WARNING)  # the root at WARNING: onnx_ir's warnings would be recorded here
    onnx = tmp_path / "new" / "sub" / "pi.onnx"
    assert main(["export", str(run), "--onnx", str(onnx), "--check"]) == 0
    out, err = capfd.readouterr()
    assert out.splitlines()[0] == f"wrote {onnx} and {onnx.with_suffix('.json')} (created {tmp_path / 'new'})"
    assert "PASS" in out and onnx.is_file()
    assert "WARNING" not in err, err
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []


@pytest.mark.slow
def test_export_onnx_refuses_a_path_its_sidecar_would_overwrite(run, tmp_path):
    from symrl.policy.export import ExportError, export_onnx

    pi = symrl.policy.load(run)
    with pytest.raises(ExportError, match=r"pi\.json: the ONNX file must end in \.onnx"):
        export_onnx(pi, tmp_path / "pi.json")
    assert list(tmp_path.iterdir()) == []


# --- the A1 video shows the robot ---------------------------------------------------------------------

RENDER_A1 = """
import sys
import mujoco
import numpy as np
from symrl.envs import load
env = load("a1-locomotion")
mj = env.mj_model
frames = {"qpos": mj.qpos0[None], "mocap_pos": np.zeros((1, 0, 3)), "mocap_quat": np.zeros((1, 0, 4))}
shown = env.render_frames(frames, width=64, height=48)[0]
floor = env.render_frames(frames, width=64, height=48, scene_option=mujoco.MjvOption())[0]
np.savez(sys.argv[1], shown=shown, floor=floor, groups=np.array(env.scene_option().geomgroup))
"""


@pytest.mark.slow
def test_the_a1_video_shows_the_robot(tmp_path):
    """Menagerie's A1 puts every geom in group 3 (its collision class; the meshes are stripped), which
    MuJoCo's default scene option hides: rendered with it, the robot's pixels are there; with MuJoCo's
    default, only the floor."""
    out = tmp_path / "a1.npz"
    subprocess.run([sys.executable, "-c", RENDER_A1, str(out)], check=True, env={**os.environ, "MUJOCO_GL": "egl"})
    r = np.load(out)
    assert r["groups"].tolist() == [1, 1, 1, 1, 0, 0]  # MuJoCo's default groups 0-2, and the A1's group 3
    assert r["shown"].shape == (48, 64, 3)
    robot = np.abs(r["shown"].astype(int) - r["floor"].astype(int)).max(axis=-1) > 30
    assert robot.sum() >= 60, robot.sum()  # the trunk and legs: ~190 of the 3,072 pixels at qpos0
    rows, cols = np.nonzero(robot)
    assert 16 <= cols.mean() <= 48 and rows.mean() >= 12  # around the tracked trunk, not at the image's edge

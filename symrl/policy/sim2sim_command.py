"""`symrl sim2sim RUN_OR_ONNX`: an exported policy on the robot's full model in CPU MuJoCo (`symrl.policy.sim2sim`)."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("sim2sim", help="run an exported policy in CPU MuJoCo on the robot's full model",
                       description="Run the ONNX policy with onnxruntime in CPU MuJoCo (mj_step) on the robot's full "
                                   "model (all contacts, the model file's solver), at the task's control rate, with "
                                   "the delay, observation noise and pushes of the task's randomisation. The input "
                                   "is built from the sidecar alone; reward, episode end and initial state are the "
                                   "task's. Reports return, episode length and fall rate, beside MJX's "
                                   "deterministic evaluation of the checkpoint when a run folder is given, and "
                                   "writes a plot. Exit 2 on bad input.")
    p.add_argument("source", metavar="RUN_OR_ONNX",
                   help="a run folder of `symrl train` (its policy is exported first), or an .onnx file with its "
                        ".json sidecar beside it")
    p.add_argument("--checkpoint", choices=("last", "best"), default="last",
                   help="with a run folder: the last iteration's checkpoint or each seed's best (default last)")
    p.add_argument("--policy-seed", type=int, default=0, metavar="I",
                   help="with a run folder: which of the run's seeds (default 0)")
    p.add_argument("--allow-spec-change", action="store_true",
                   help="load a checkpoint trained under another version of the task's spec (its recorded hash)")
    p.add_argument("--onnx", metavar="FILE", help="with a run folder: export to FILE (default a temporary folder)")
    p.add_argument("--run", metavar="RUN",
                   help="with an .onnx file: the run folder whose MJX evaluation to report beside (same task)")
    p.add_argument("--episodes", type=int, default=8, metavar="N", help="episodes (default 8)")
    p.add_argument("--steps", type=int, metavar="T",
                   help="at most T control steps an episode (default the task's episode length)")
    p.add_argument("--seed", type=int, default=0,
                   help="the resets are MJX evaluation's of this seed, episode for episode; the randomisation "
                        "draws from it too (default 0)")
    p.add_argument("--no-noise", action="store_true", help="no delay, observation noise or pushes")
    p.add_argument("--video", metavar="FILE", help="write the first episode as FILE (.gif, .mp4, .png)")
    p.add_argument("--out", metavar="DIR",
                   help="folder of the plot sim2sim-<task>.png (default the run folder, else the .onnx file's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_sim2sim)


def _fail(msg: str):
    from symrl.errors import UsageError

    raise UsageError(f"symrl sim2sim: {msg}")


def _policy(run, args):
    from symrl.envs import UnknownEnvError
    from symrl.policy import PolicyError, load

    try:
        return load(run, seed=args.policy_seed, checkpoint=args.checkpoint, allow_spec_change=args.allow_spec_change)
    except (PolicyError, UnknownEnvError) as e:
        _fail(str(e))


def run_sim2sim(args) -> int:
    from symrl.policy.evaluate import VIDEO_SUFFIXES

    if args.episodes < 1:
        _fail(f"--episodes must be at least 1, got {args.episodes}")
    if args.steps is not None and args.steps < 1:
        _fail(f"--steps must be at least 1, got {args.steps}")
    if args.video and not args.video.endswith(VIDEO_SUFFIXES):
        _fail(f"--video {args.video}: the video must be .gif, .mp4 or .png")
    if args.video and "DISPLAY" not in os.environ:
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported
    from symrl.envs import UnknownEnvError
    from symrl.envs import load as load_env
    from symrl.policy.evaluate import episodes as mjx_episodes
    from symrl.policy.evaluate import write_video
    from symrl.policy.export import ExportError, export_onnx
    from symrl.policy.sim2sim import Sim2SimError, episodes, plot, read_sidecar

    src = Path(args.source)
    tmp = None
    try:
        if src.suffix == ".onnx":
            if args.onnx:
                _fail("--onnx is for a run folder; the input is already an .onnx file")
            if not src.is_file():
                _fail(f"{src}: no such file")
            onnx, run = src, args.run
            side = read_sidecar(src.with_suffix(".json"))
            pi = _policy(run, args) if run else None
            if pi is not None and pi.task != side["task"]:
                _fail(f"--run {run}: a run of {pi.task}, but {src.with_suffix('.json')} is a policy of {side['task']}")
        else:
            if not src.is_dir():
                _fail(f"{src}: neither a run folder nor an .onnx file")
            if args.run:
                _fail("--run is for an .onnx input; a run folder is its own run")
            run, pi = src, _policy(src, args)
            if args.onnx:
                onnx = Path(args.onnx)
            else:
                tmp = tempfile.TemporaryDirectory(prefix="symrl-sim2sim-")
                onnx = Path(tmp.name) / f"{pi.task}.onnx"
            try:
                export_onnx(pi, onnx, pi.make_env())
            except ExportError as e:
                _fail(str(e))
            side = read_sidecar(onnx.with_suffix(".json"))
        saved = {k: tuple(v) if isinstance(v, list) else v for k, v in side.get("env", {}).items()}
        env = load_env(side["task"], **saved)
        res = episodes(onnx, side, env, args.episodes, seed=args.seed, randomize=not args.no_noise,
                       length=args.steps)
    except Sim2SimError as e:
        _fail(str(e))
    except UnknownEnvError as e:  # the model files not found, among others
        _fail(str(e))
    finally:
        if tmp is not None:
            tmp.cleanup()
    result = {"source": str(src), "task": side["task"], "method": side["method"], "seed_index": side["seed_index"],
              "iteration": side["iteration"], "randomization": not args.no_noise, "control_rate_hz":
              side["control"]["rate_hz"], "sim2sim": res.summary()}
    mjx_returns = None
    if pi is not None:
        ep = mjx_episodes(pi, pi.make_env(), args.episodes, seed=args.seed, length=args.steps)
        result["mjx"] = {k: v for k, v in ep.summary().items() if k != "return_ci95"}
        result["mjx"]["fall_rate"] = float((ep.lengths < int(args.steps or env.episode_length)).mean())
        mjx_returns = ep.returns
    out = Path(args.out) if args.out else (Path(run) if run else onnx.parent)
    result["plot"] = str(plot(out / f"sim2sim-{side['task']}.png", res, mjx_returns,
                              f"{side['task']} {side['method']} (iteration {side['iteration']}): sim2sim vs MJX"))
    if args.video:
        try:
            frames = env.render_frames(res.frames_state)
            result["video"] = str(write_video(args.video, frames, fps=1.0 / res.dt))
        except (ValueError, AttributeError) as e:
            _fail(f"--video: {e}")
    if args.json:
        print(json.dumps(result, indent=2), file=args.stdout)
    else:
        s = result["sim2sim"]
        print(f"{side['task']} {side['method']} (seed {side['seed_index']}, iteration {side['iteration']}), "
              f"{result['control_rate_hz']:g} Hz, randomisation {'on' if result['randomization'] else 'off'}:",
              file=args.stdout)
        rows = [("sim2sim (MuJoCo, full model)", s)] + ([("MJX (deterministic)", result["mjx"])] if pi else [])
        for name, r in rows:
            print(f"  {name:30s} return {r['return_mean']:10.2f} ± {r['return_std']:.2f}, mean length "
                  f"{r['length_mean']:.1f} steps, fall rate {r['fall_rate']:.2f} over {r['episodes']} episodes",
                  file=args.stdout)
        if res.gaits is not None:
            print("  gait (sim2sim)                 " + gait_line(res.gaits), file=args.stdout)
        print(f"wrote {result['plot']}" + (f" and {result['video']}" if args.video else ""), file=args.stdout)
    sys.stdout.flush()
    return 0


def gait_line(gaits) -> str:
    """The episodes' gait in a line: the circular mean phase offset of each foot pair (0.5: a symmetric
    walk or trot) and the mean |offset − 0.5|, over the episodes that have them, or why none has (`symrl.gait`)."""
    import numpy as np

    from symrl.gait import pair_means

    offsets = np.stack([g.offsets for g in gaits])
    seen = np.isfinite(offsets)
    if not seen.any():
        return gaits[0].reasons[0] if gaits[0].reasons else "no stride: no touchdowns"
    mean = pair_means(offsets)
    return (f"phase offsets {', '.join(f'{x:.2f}' for x in mean)}, |offset - 0.5| "
            f"{float(np.mean(np.abs(offsets[seen] - 0.5))):.3f} over {int(seen.any(axis=1).sum())} episode(s)")

"""`symrl eval RUN` and `symrl export RUN --onnx FILE`: a trained policy out of its run folder."""

from __future__ import annotations

import json
import os
import sys


def _common(p) -> None:
    p.add_argument("run", metavar="RUN", help="a run folder of `symrl train` (or a checkpoint file in one)")
    p.add_argument("--checkpoint", choices=("last", "best"), default="last",
                   help="the last iteration's checkpoint, or each seed's best evaluation (default last)")
    p.add_argument("--policy-seed", type=int, default=0, metavar="I", help="which of the run's seeds (default 0)")


def register(sub) -> None:
    p = sub.add_parser("eval", help="deterministic episodes of a trained policy: returns, video",
                       description="Run deterministic episodes of a trained policy on its task (with the [env] "
                                   "parameters it trained with): mean return with a bootstrap 95% interval, episode "
                                   "lengths, and optionally a video of the first episode. Exit 2 on bad input.")
    _common(p)
    p.add_argument("--episodes", type=int, default=16, metavar="N", help="episodes, run in parallel (default 16)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the resets (default 0)")
    p.add_argument("--video", metavar="FILE",
                   help="write the first episode as FILE (.gif; .mp4 with imageio-ffmpeg; .png: four of its "
                        "frames side by side, from the reset to the end)")
    p.add_argument("--size", default="480x360", metavar="WxH", help="video frame size (default 480x360)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_eval)

    p = sub.add_parser("export", help="export a trained policy as ONNX with a JSON sidecar",
                       description="Write the policy (normaliser and mirror structure inside) as an ONNX file and "
                                   "its sidecar FILE.json (observation layout, normaliser, action meaning, control "
                                   "rate). --check runs it with onnxruntime: actions equal JAX's, and for sym, marl "
                                   "and emlp the exported model is equivariant (exit 1 if not). Exit 2 on bad input.")
    _common(p)
    p.add_argument("--onnx", required=True, metavar="FILE", help="the ONNX file to write")
    p.add_argument("--check", action="store_true",
                   help="check the file with onnxruntime on 1,000 observations (tolerance 1e-5)")
    p.set_defaults(func=run_export)


def _load(args, prog):
    """(policy, its task's env with the run's [env] parameters), or one line on bad input."""
    from symrl.envs import UnknownEnvError
    from symrl.errors import UsageError
    from symrl.policy import PolicyError, load

    try:
        pi = load(args.run, seed=args.policy_seed, checkpoint=args.checkpoint)
        return pi, pi.make_env()
    except (PolicyError, UnknownEnvError) as e:
        raise UsageError(f"symrl {prog}: {e}") from None


def run_eval(args) -> int:
    from symrl.errors import UsageError
    from symrl.policy.evaluate import VIDEO_SUFFIXES  # imports no mujoco: MUJOCO_GL is set below

    if args.episodes < 1:
        raise UsageError(f"symrl eval: --episodes must be at least 1, got {args.episodes}")
    try:
        width, height = (int(x) for x in args.size.lower().split("x"))
        assert width > 0 and height > 0
    except (ValueError, AssertionError):
        raise UsageError(f"symrl eval: --size must be WIDTHxHEIGHT, got {args.size!r}") from None
    if args.video and not args.video.endswith(VIDEO_SUFFIXES):
        raise UsageError(f"symrl eval: --video {args.video}: the video must be .gif, .mp4 or .png")
    if args.video and "DISPLAY" not in os.environ:
        os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported
    from symrl.policy.evaluate import episodes, write_video

    pi, env = _load(args, "eval")
    ep = episodes(pi, env, args.episodes, seed=args.seed)
    result = {"run": str(args.run), "task": pi.task, "method": pi.method_name, "seed_index": pi.seed_index,
              "checkpoint": str(pi.checkpoint), "iteration": pi.iteration, **ep.summary()}
    if args.video:
        try:
            frames = env.render_frames(ep.frames_state, width=width, height=height)
            result["video"] = str(write_video(args.video, frames, fps=1.0 / ep.dt))
            result["video_frames"] = len(frames)
        except (ValueError, AttributeError) as e:
            raise UsageError(f"symrl eval: --video: {e}") from None
    if args.json:
        print(json.dumps(result, indent=2), file=args.stdout)
    else:
        lo, hi = result["return_ci95"]
        print(f"{pi.task} {pi.method_name} (seed {pi.seed_index}, iteration {pi.iteration}): return "
              f"{result['return_mean']:.2f} ± {result['return_std']:.2f} over {result['episodes']} episodes "
              f"(95% CI {lo:.2f} .. {hi:.2f}), mean length {result['length_mean']:.1f} steps", file=args.stdout)
        if args.video:
            print(f"wrote {result['video']} ({result['video_frames']} frames)", file=args.stdout)
    sys.stdout.flush()
    return 0


def run_export(args) -> int:
    from symrl.errors import UsageError
    from symrl.policy.export import ExportError, check, export_onnx

    pi, env = _load(args, "export")
    try:
        onnx_path, side = export_onnx(pi, args.onnx, env)
        print(f"wrote {onnx_path} and {side}", file=args.stdout)
        if not args.check:
            return 0
        res = check(onnx_path, pi)
    except ExportError as e:
        raise UsageError(f"symrl export: {e}") from None
    eq = "not checked (not symmetric by construction)" if res["equivariance"] is None else f"{res['equivariance']:.2e}"
    print(f"check on {res['observations']} observations: |onnx - jax| {res['onnx_vs_jax']:.2e}, "
          f"|pi(M_s s) - M_a pi(s)| {eq}: {'PASS' if res['passed'] else 'FAIL'} (tolerance 1e-05)", file=args.stdout)
    return 0 if res["passed"] else 1

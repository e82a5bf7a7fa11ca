"""`symrl eval RUN` and `symrl export RUN --onnx FILE`: a trained policy out of its run folder;
`register` adds `symrl sim2sim` too (`symrl.policy.sim2sim_command`)."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path


def _common(p) -> None:
    p.add_argument("run", metavar="RUN", help="a run folder of `symrl train` (or a checkpoint file in one)")
    p.add_argument("--checkpoint", choices=("last", "best"), default="last",
                   help="the last iteration's checkpoint, or each seed's best evaluation (default last)")
    p.add_argument("--policy-seed", type=int, default=0, metavar="I", help="which of the run's seeds (default 0)")
    p.add_argument("--allow-spec-change", action="store_true",
                   help="load a policy whose checkpoint records another hash of the task's spec (joint table, "
                        "observation blocks) than tasks/<task>.toml has now; without it, exit 2")


def register(sub) -> None:
    p = sub.add_parser("eval", help="deterministic episodes of a trained policy: returns, video",
                       description="Run deterministic episodes of a trained policy on its task (with the [env] "
                                   "parameters it trained with): mean return with a bootstrap 95% interval, episode "
                                   "lengths, and optionally a video of the first episode. Exit 2 on bad input.")
    _common(p)
    p.add_argument("--episodes", type=int, default=16, metavar="N", help="episodes, run in parallel (default 16)")
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the resets (default 0)")
    p.add_argument("--video", metavar="FILE",
                   help="write the first episode as FILE: .gif (in real time, at most 25 frames a second: every "
                        "k-th control step), .mp4 (every control step; needs imageio and imageio-ffmpeg) or .png "
                        "(four of its frames side by side, from the reset to the end). Missing folders of FILE "
                        "are created; a FILE that is a folder, or whose folder cannot be written, is refused "
                        "before the episodes run")
    p.add_argument("--size", metavar="WxH", help="video frame size (default 240x180 for .gif, 480x360 for .mp4 "
                                                 "and .png)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_eval)

    p = sub.add_parser("export", help="export a trained policy as ONNX with a JSON sidecar",
                       description="Write the policy (normaliser and mirror structure inside) as an ONNX file and "
                                   "its sidecar FILE.json (observation layout, normaliser, action meaning, control "
                                   "rate). --check runs it with onnxruntime: actions equal JAX's, and for sym, marl "
                                   "and emlp the exported model is equivariant (exit 1 if not). Exit 2 on bad input.")
    _common(p)
    p.add_argument("--onnx", required=True, metavar="FILE",
                   help="the ONNX file to write, ending in .onnx (the sidecar is FILE with .json instead); missing "
                        "folders of FILE are created (the 'wrote' line says so); a FILE that is a folder, or whose "
                        "folder cannot be written, is refused before the policy is loaded")
    p.add_argument("--check", action="store_true",
                   help="check the file with onnxruntime on 1,000 observations (tolerance 1e-5)")
    p.set_defaults(func=run_export)

    from symrl.policy import sim2sim_command  # `symrl sim2sim`: its parser lives beside its code

    sim2sim_command.register(sub)


def _load(args, prog):
    """(policy, its task's env with the run's [env] parameters), or one line on bad input."""
    from symrl.envs import UnknownEnvError
    from symrl.errors import UsageError
    from symrl.policy import PolicyError, load

    try:
        pi = load(args.run, seed=args.policy_seed, checkpoint=args.checkpoint,
                  allow_spec_change=args.allow_spec_change)
        return pi, pi.make_env()
    except (PolicyError, UnknownEnvError) as e:
        raise UsageError(f"symrl {prog}: {e}") from None


def out_path(prog: str, flag: str, value: str, suffixes: tuple[str, ...]) -> Path | None:
    """Check a file a command will write, before any work: `value` ends in one of `suffixes`, is not
    a folder, and its nearest existing ancestor folder is a folder this process can create a file in
    (tried with a temporary file). Returns the outermost folder of `value` that does not exist yet
    (the writer creates it), or None.

    Raises:
        UsageError: one line naming `flag` and `value`.
    """
    import tempfile

    from symrl.errors import UsageError

    path = Path(value)
    where = f"symrl {prog}: {flag} {value}"
    if path.suffix not in suffixes:
        raise UsageError(f"{where}: the file must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise UsageError(f"{where}: is a folder; name the file to write in it")
    missing, folder = None, path.parent
    while not folder.exists() and folder != folder.parent:
        missing, folder = folder, folder.parent
    if not folder.is_dir():
        raise UsageError(f"{where}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".symrl-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise UsageError(f"{where}: cannot write in {folder} ({e.strerror or type(e).__name__})") from None
    return missing


def _needs(where: str, modules: tuple[str, ...], install: str) -> None:
    """Raise `UsageError` (one line: `where`, the missing module) unless every module of `modules` imports."""
    import importlib

    from symrl.errors import UsageError

    for m in modules:
        try:
            importlib.import_module(m)
        except ImportError:
            raise UsageError(f"{where}: needs {m} (pip install {install})") from None


def run_eval(args) -> int:
    from symrl.errors import UsageError
    # imports no mujoco: MUJOCO_GL is set below
    from symrl.policy.evaluate import VIDEO_SIZE, VIDEO_SUFFIXES, check_video_dependencies, gif_stride

    if args.episodes < 1:
        raise UsageError(f"symrl eval: --episodes must be at least 1, got {args.episodes}")
    size = args.size
    if size is None:
        width, height = VIDEO_SIZE.get(Path(args.video).suffix if args.video else ".mp4", VIDEO_SIZE[".mp4"])
    else:
        try:
            width, height = (int(x) for x in size.lower().split("x"))
            assert width > 0 and height > 0
        except (ValueError, AssertionError):
            raise UsageError(f"symrl eval: --size must be WIDTHxHEIGHT, got {size!r}") from None
    created = None
    if args.video:
        created = out_path("eval", "--video", args.video, VIDEO_SUFFIXES)
        try:
            check_video_dependencies(args.video)
        except ValueError as e:
            raise UsageError(f"symrl eval: --video {e}") from None
        if "DISPLAY" not in os.environ:
            os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco is imported
    from symrl.policy.evaluate import episodes, write_video

    pi, env = _load(args, "eval")
    ep = episodes(pi, env, args.episodes, seed=args.seed)
    result = {"run": str(args.run), "task": pi.task, "method": pi.method_name, "seed_index": pi.seed_index,
              "checkpoint": str(pi.checkpoint), "iteration": pi.iteration, **ep.summary()}
    if args.video:
        import jax

        # a GIF shows every k-th control step: only those are rendered (MuJoCo's software renderer is slow)
        k = gif_stride(1.0 / ep.dt) if Path(args.video).suffix == ".gif" else 1
        shown = jax.tree_util.tree_map(lambda x: x[::k], ep.frames_state)
        try:
            frames = env.render_frames(shown, width=width, height=height)
            result["video"] = str(write_video(args.video, frames, fps=1.0 / (k * ep.dt)))
        except (ValueError, AttributeError) as e:
            raise UsageError(f"symrl eval: --video: {e}") from None
        result["video_frames"] = len(frames)
        if created is not None:
            result["video_created_folder"] = str(created)
    if args.json:
        print(json.dumps(result, indent=2), file=args.stdout)
    else:
        lo, hi = result["return_ci95"]
        print(f"{pi.task} {pi.method_name} (seed {pi.seed_index}, iteration {pi.iteration}): return "
              f"{result['return_mean']:.2f} ± {result['return_std']:.2f} over {result['episodes']} episodes "
              f"(95% CI {lo:.2f} .. {hi:.2f}), mean length {result['length_mean']:.1f} steps", file=args.stdout)
        if args.video:
            made = f", created {created}" if created is not None else ""
            print(f"wrote {result['video']} ({result['video_frames']} frames{made})", file=args.stdout)
    sys.stdout.flush()
    return 0


def run_export(args) -> int:
    from symrl.errors import UsageError
    from symrl.policy.export import ExportError, check, export_onnx

    created = out_path("export", "--onnx", args.onnx, (".onnx",))
    # jax2onnx imports onnxruntime itself: the export needs both, --check or not
    _needs(f"symrl export: --onnx {args.onnx}", ("onnxruntime", "jax2onnx"), "'symrl[export]'")
    side = Path(args.onnx).with_suffix(".json")
    if side.is_dir():
        raise UsageError(f"symrl export: --onnx {args.onnx}: its sidecar {side} is a folder")
    pi, env = _load(args, "export")
    try:
        onnx_path, side = export_onnx(pi, args.onnx, env)
        made = f" (created {created})" if created is not None else ""
        print(f"wrote {onnx_path} and {side}{made}", file=args.stdout)
        if not args.check:
            return 0
        res = check(onnx_path, pi)
    except ExportError as e:
        raise UsageError(f"symrl export: {e}") from None
    eq = "not checked (not symmetric by construction)" if res["equivariance"] is None else f"{res['equivariance']:.2e}"
    print(f"check on {res['observations']} observations: |onnx - jax| {res['onnx_vs_jax']:.2e}, "
          f"|pi(M_s s) - M_a pi(s)| {eq}: {'PASS' if res['passed'] else 'FAIL'} (tolerance 1e-05)", file=args.stdout)
    return 0 if res["passed"] else 1

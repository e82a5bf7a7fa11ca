"""The `symrl` command line.

Each sub-command lives beside the code it drives (``symrl/<area>/command.py``) and exposes
``register(subparsers)``, which adds its parser and sets ``func(args) -> exit status``; ``func``
prints its report to ``args.stdout`` (see `main`). `commands` lists them.
Exit status: 0 success, 1 a check failed, 2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable

from symrl.errors import UsageError
from symrl.user_modules import IMPORT_VAR, import_user_modules


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise UsageError(f"{self.prog}: {message}")


def commands() -> dict[str, Callable]:
    """Each area's command module's ``register``, in the order `symrl --help` lists them. Imported
    here, not at the top, so that importing this module stays cheap (`compile_cache` must run before
    jax is imported)."""
    from symrl.audit import command as audit
    from symrl.compare import command as compare
    from symrl.envs import command as envs
    from symrl.policy import command as policy
    from symrl.train import command as train

    return {  # area: the sub-commands its register adds
        "audit": audit.register,  # audit
        "train": train.register,  # train
        "compare": compare.register,  # compare, summary
        "policy": policy.register,  # eval, export, sim2sim
        "envs": envs.register,  # tasks
    }


def build_parser() -> argparse.ArgumentParser:
    from symrl import __version__

    parser = _Parser(prog="symrl", description="Morphological-symmetry-aware deep RL.",
                     epilog=f"{IMPORT_VAR}=MODULE[,FILE.py,...]: modules every command imports first, e.g. one that "
                            "registers a task of your own (symrl.envs.register; docs/add_a_task.md).")
    parser.add_argument("--version", action="version", version=f"symrl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for register in commands().values():
        register(sub)
    return parser


def cache_dir() -> str:
    """The JAX compilation cache folder: ``$SYMRL_JAX_CACHE``, by default ``~/.cache/symrl/jax``
    (outside any clone); empty means no cache."""
    return os.environ.get("SYMRL_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "symrl", "jax"))


def compile_cache() -> str | None:
    """Turn on JAX's persistent compilation cache in `cache_dir()`, so that a rerun skips XLA's
    compiles (tens of seconds per program for the MJX tasks on CPU); a ``JAX_COMPILATION_CACHE_DIR``
    already set wins. Works through the environment, so it must run before jax is imported; returns
    the folder in use, or None."""
    path = cache_dir()
    if path and "jax" not in sys.modules:
        path = os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)
        os.makedirs(path, exist_ok=True)
    return os.environ.get("JAX_COMPILATION_CACHE_DIR") or None


def main(argv: list[str] | None = None) -> int:
    """Run one sub-command. Its function prints its results to ``args.stdout``; under ``--json``
    that is the only thing on stdout: everything else printed meanwhile goes to stderr (e.g. a
    library's prints at import), so the output pipes into a JSON reader."""
    from symrl.symmetry import SpecError

    try:
        args = build_parser().parse_args(argv)
        compile_cache()
        import_user_modules()
        args.stdout = sys.stdout
        json_only = getattr(args, "json", False)
        with contextlib.redirect_stdout(sys.stderr) if json_only else contextlib.nullcontext():
            return int(args.func(args) or 0)
    except (UsageError, SpecError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

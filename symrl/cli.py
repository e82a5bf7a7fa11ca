"""The `symrl` command line.

Each sub-command lives beside the code it drives (``symrl/<area>/command.py``) and exposes
``register(subparsers)``, which adds its parser and sets ``func(args) -> exit status``; ``func``
prints its report to ``args.stdout`` (see `main`).
Exit status: 0 success, 1 a check failed, 2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

# sub-command modules, in the order `symrl --help` lists them
COMMANDS = ("symrl.audit.command", "symrl.train.command", "symrl.compare.command", "symrl.policy.command",
            "symrl.envs.command")


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    from symrl import __version__

    parser = _Parser(prog="symrl", description="Morphological-symmetry-aware deep RL.")
    parser.add_argument("--version", action="version", version=f"symrl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name == name:  # sub-command not built yet
                continue
            raise
        mod.register(sub)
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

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

IMPORT_VAR = "SYMRL_IMPORT"
"""Modules (dotted names or ``.py`` files, comma-separated) every command imports first: a task of
your own registers itself there (`symrl.envs.register`), and every command then finds it by name."""


class UsageError(Exception):
    """Bad input from the user: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    from symrl import __version__

    parser = _Parser(prog="symrl", description="Morphological-symmetry-aware deep RL.",
                     epilog=f"{IMPORT_VAR}=MODULE[,FILE.py,...]: modules every command imports first, e.g. one that "
                            "registers a task of your own (symrl.envs.register; docs/add_a_task.md).")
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


def import_user_modules() -> list[str]:
    """Import what `IMPORT_VAR` names; returns the names. One line (UsageError) on one that fails."""
    import importlib.util

    done = []
    for item in filter(None, (x.strip() for x in os.environ.get(IMPORT_VAR, "").split(","))):
        try:
            if item.endswith(".py"):
                path = os.path.abspath(item)
                spec = importlib.util.spec_from_file_location(os.path.splitext(os.path.basename(path))[0], path)
                if spec is None or not os.path.isfile(path):
                    raise FileNotFoundError(f"no file {item}")
                mod = importlib.util.module_from_spec(spec)
                sys.modules[spec.name] = mod
                spec.loader.exec_module(mod)
            else:
                importlib.import_module(item)
        except Exception as e:  # the user's module: its error is theirs, in one line
            raise UsageError(f"{IMPORT_VAR}: {item}: {type(e).__name__}: {e}") from None
        done.append(item)
    return done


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

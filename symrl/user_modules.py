"""The modules of your own that every command imports first (``SYMRL_IMPORT``): a task you define
registers itself there (`symrl.envs.register`), and every command then finds it by name."""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys

from symrl.errors import UsageError

IMPORT_VAR = "SYMRL_IMPORT"
"""Modules (dotted names or ``.py`` files, comma-separated) every command imports first."""


def import_user_modules() -> list[str]:
    """Import what `IMPORT_VAR` names; returns the names. One line (UsageError) on one that fails."""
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

"""Files replaced whole (`write_atomic`, `write_json`), so that a reader, a killed process or a full
disk never leaves half a file where a whole one was. Run folders (checkpoints, config.json,
summary.json, the metrics a resume truncates) and compare folders (compare.json, the report
tables) are written this way."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
from typing import Any


def write_atomic(path: str | os.PathLike, data: str | bytes) -> Path:
    """Replace `path` by `data` whole: the bytes go to a temporary file in the same folder, are
    fsynced, and the file then takes `path`'s name (os.replace), so a reader sees the old file or
    the new one, never part of one. Text is written as UTF-8."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}.{threading.get_ident()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """`obj` as indented JSON (and a final newline), written with `write_atomic`."""
    return write_atomic(path, json.dumps(obj, indent=2) + "\n")

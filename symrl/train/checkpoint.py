"""Checkpoints without pickle: the whole `TrainState` as msgpack (flax.serialization), atomically.

A checkpoint holds the network parameters, the optimiser state (Adam moments, the adaptive
learning rate), both normalisers, the PRNG key, the iteration and, where they fit `checkpoint_envs_mib`, the
envs mid-episode, so that a resumed run continues exactly where the interrupted one stopped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization

CHECKPOINT = "checkpoint.msgpack"


def save_checkpoint(path: str | os.PathLike, state, meta: dict[str, Any] | None = None) -> Path:
    """Write `state` (any pytree of arrays) and JSON-able `meta` to `path`, atomically: the bytes
    go to a temporary file in the same folder, which then replaces `path` (os.replace)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    host = jax.device_get(state)
    payload = {"state": serialization.to_state_dict(host), "meta": json.dumps(meta or {})}
    data = serialization.msgpack_serialize(payload)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON metadata saved with a checkpoint (task, method, seeds, config, iteration)."""
    return json.loads(serialization.msgpack_restore(Path(path).read_bytes())["meta"])


def load_checkpoint(path: str | os.PathLike, template):
    """Restore a checkpoint into the structure of `template` (e.g. a freshly initialised state).

    Returns:
        (state, meta)

    Raises:
        FileNotFoundError, ValueError (structure or shape mismatch, e.g. another method or --seeds).
    """
    payload = serialization.msgpack_restore(Path(path).read_bytes())
    state = serialization.from_state_dict(template, payload["state"])
    ref, got = jax.tree_util.tree_leaves(template), jax.tree_util.tree_leaves(state)
    for a, b in zip(ref, got):
        if np.shape(a) != np.shape(b):
            raise ValueError(f"{path}: checkpoint leaf of shape {np.shape(b)} where {np.shape(a)} is expected "
                             f"(another method, task, config or --seeds?)")
    state = jax.tree_util.tree_map(lambda a, b: np.asarray(b, dtype=np.asarray(a).dtype), template, state)
    return state, json.loads(payload["meta"])

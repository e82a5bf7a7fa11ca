"""Checkpoints without pickle: the whole `TrainState` as msgpack (flax.serialization), atomically.

A checkpoint holds the network parameters, the optimiser state (Adam moments, the adaptive
learning rate), both normalisers, the PRNG key, the iteration and, where they fit `checkpoint_envs_mib`, the
envs mid-episode, so that a resumed run continues exactly where the interrupted one stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization

from symrl.files import write_atomic


class CheckpointError(ValueError):
    """A checkpoint file that cannot be read back as written: not msgpack, truncated, a folder, or
    bytes changed since it was written (its checksum differs). One line naming the file."""


CHECKPOINT = "checkpoint.msgpack"
BEST = "best.msgpack"
"""Beside the last checkpoint: each seed's policy at its best deterministic evaluation (`save_best`)."""


def save_checkpoint(path: str | os.PathLike, state, meta: dict[str, Any] | None = None) -> Path:
    """Write `state` (any pytree of arrays) and JSON-able `meta` to `path`, atomically: the bytes
    go to a temporary file in the same folder, which then replaces `path` (`write_atomic`). The file
    holds the SHA-256 of the serialised state and meta, which `read_checkpoint` verifies."""
    host = jax.device_get(state)
    return _write(Path(path), serialization.to_state_dict(host), meta or {})


def _digest(state_dict, meta_json: str) -> str:
    return hashlib.sha256(serialization.msgpack_serialize(state_dict) + meta_json.encode()).hexdigest()


def _write(path: Path, state_dict, meta: dict[str, Any]) -> Path:
    meta_json = json.dumps(meta)
    data = serialization.msgpack_serialize({"state": state_dict, "meta": meta_json,
                                            "sha256": _digest(state_dict, meta_json)})
    return write_atomic(path, data)


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The payload of a checkpoint file: ``state`` (a state dict of numpy arrays) and ``meta`` (a
    dict), after checking its checksum (files written before checksums were kept are read as they are).

    Raises:
        FileNotFoundError: no such file.
        CheckpointError: one line naming the file: unreadable, not a symrl checkpoint, or changed.
    """
    path = Path(path)
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
        state, meta_json = payload["state"], payload["meta"]
        meta = json.loads(meta_json)
    except FileNotFoundError:
        raise
    except Exception as e:  # noqa: BLE001 - msgpack, OSError (a folder), KeyError, JSON: all the same bad file
        raise CheckpointError(f"{path}: not a symrl checkpoint, or a damaged one ({type(e).__name__}: "
                              f"{' '.join(str(e).split())[:200]})") from None
    if "sha256" in payload and payload["sha256"] != _digest(state, meta_json):
        raise CheckpointError(f"{path}: the checkpoint's bytes changed since it was written (checksum mismatch)")
    return {"state": state, "meta": meta}


def read_meta(path: str | os.PathLike) -> dict[str, Any]:
    """The JSON metadata saved with a checkpoint (task, method, seeds, config, iteration)."""
    return read_checkpoint(path)["meta"]


def load_checkpoint(path: str | os.PathLike, template):
    """Restore a checkpoint into the structure of `template` (e.g. a freshly initialised state).

    Returns:
        (state, meta)

    Raises:
        FileNotFoundError, CheckpointError (unreadable or changed), ValueError (structure or shape
        mismatch, e.g. another method or --seeds).
    """
    payload = read_checkpoint(path)
    state = serialization.from_state_dict(template, payload["state"])
    ref, got = jax.tree_util.tree_leaves(template), jax.tree_util.tree_leaves(state)
    for a, b in zip(ref, got):
        if np.shape(a) != np.shape(b):
            raise ValueError(f"{path}: checkpoint leaf of shape {np.shape(b)} where {np.shape(a)} is expected "
                             f"(another method, task, config or --seeds?)")
    # the template's dtype, not its values: a multi-process template's leaves may span other processes
    dtype = lambda a: a.dtype if hasattr(a, "dtype") else np.asarray(a).dtype  # noqa: E731
    state = jax.tree_util.tree_map(lambda a, b: np.asarray(b, dtype=dtype(a)), template, state)
    return state, payload["meta"]


def save_best(path: str | os.PathLike, state, returns, iteration: int, meta: dict[str, Any]) -> bool:
    """Keep, per seed, the policy (``params``, ``obs_stats``) of its best evaluation return so far
    in `path`: seeds whose `returns` beat the file's (or every seed, for a new file) take
    `state`'s, the others keep theirs. The meta records ``best_returns`` and ``best_iterations``
    per seed. Returns whether the file changed. `symrl.policy.load(run, checkpoint="best")` reads it.
    """
    path = Path(path)
    new = serialization.to_state_dict(jax.device_get({"params": state.params, "obs_stats": state.obs_stats}))
    returns = [float(r) for r in returns]
    if path.exists():
        payload = read_checkpoint(path)
        old_meta = payload["meta"]
        best, at = old_meta["best_returns"], old_meta["best_iterations"]
        better = np.array([np.isfinite(r) and (not np.isfinite(b) or r > b) for r, b in zip(returns, best)])
        if not better.any():
            return False

        def pick(n, o):
            b = better.reshape((-1,) + (1,) * (np.ndim(n) - 1))
            return np.where(b, n, o)

        new = jax.tree_util.tree_map(pick, new, payload["state"])
        returns = [r if u else b for r, b, u in zip(returns, best, better)]
        iterations = [iteration if u else a for a, u in zip(at, better)]
    else:
        iterations = [iteration] * len(returns)
    _write(path, new, {**meta, "iteration": iteration, "best_returns": returns, "best_iterations": iterations})
    return True

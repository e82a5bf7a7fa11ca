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
BEST = "best.msgpack"
"""Beside the last checkpoint: each seed's policy at its best deterministic evaluation (`save_best`)."""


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
        payload = serialization.msgpack_restore(path.read_bytes())
        old_meta = json.loads(payload["meta"])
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
    data = serialization.msgpack_serialize({"state": new, "meta": json.dumps(
        {**meta, "iteration": iteration, "best_returns": returns, "best_iterations": iterations})})
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return True

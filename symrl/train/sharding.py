"""Data parallelism over devices with `jax.sharding`: one code path for 1, 2 or 8 devices.

The trainer's jitted step is written for one device; sharding annotations tell XLA's SPMD
partitioner to split the env axis over a 1-D `Mesh` (axis ``"data"``):

- the envs mid-episode and the rollout: [B, ...] and [T, B, ...] split along B, so every device
  steps its own envs (no communication);
- the flattened batch and every minibatch: split along the sample axis, env-major, so that a
  device's rollout stays on it until the minibatch shuffle;
- parameters, optimiser state and both normalisers: replicated. Means over the sharded batch
  (losses, hence gradients; the normalisers' moments; the advantage standardisation) become
  all-reduces, so every device applies the same averaged update.

Nothing depends on the device count but float summation order: the shuffle is one global
permutation and jax's partitionable threefry draws the same random numbers however the arrays are
split, so D devices reproduce 1 device with the same total batch to float32 rounding
(tests/train/test_sharding.py states the tolerance).

Several processes (hosts): `symrl.train.distributed.initialize` (``jax.distributed``) in every
process before anything touches a device; `jax.devices()` then lists every process's devices and
the same mesh spans them (``devices`` counts global devices, an equal share from each process), so
the code path is this one. Each process steps the envs on its own devices; the all-reduces cross
processes (gloo on CPU, NCCL on GPU). Host-side code reads arrays only through `to_host` (replicated
arrays: the local copy; split ones: gathered from every process, a collective that every process
must call) and places a restored state with `place_like`; every process takes the same decisions
(stop, diverge) from the same replicated values, or from `any_process`.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from symrl.train.config import ConfigError

DATA = "data"


class DeviceError(ConfigError):
    """A device count or a batch that does not divide over the devices (one line)."""


def make_mesh(devices: int = 0) -> Mesh:
    """A 1-D mesh over the first `devices` devices (0: all of them). With several processes,
    `devices` counts global devices: each process contributes its first ``devices / processes``,
    in process order (so the env axis is split into one contiguous block per process)."""
    avail, procs = jax.devices(), jax.process_count()
    n = len(avail) if devices == 0 else devices
    where = f" over {procs} processes" if procs > 1 else ""
    if not 1 <= n <= len(avail):
        raise DeviceError(f"devices: {devices} requested, {len(avail)} {avail[0].platform} device(s) available{where}")
    if procs == 1:
        return Mesh(np.array(avail[:n]), (DATA,))
    if n % procs:
        raise DeviceError(f"devices: {n} devices do not divide over {procs} processes")
    by_process = [[d for d in avail if d.process_index == p] for p in range(procs)]
    return Mesh(np.array([d for ds in by_process for d in ds[:n // procs]]), (DATA,))


def check_divisible(num_envs: int, minibatch_size: int, devices: int) -> None:
    """Every device must get the same number of envs and of minibatch samples."""
    if num_envs % devices:
        raise DeviceError(f"num_envs: {num_envs} envs do not divide over {devices} devices")
    if minibatch_size % devices:
        raise DeviceError(f"num_minibatches: minibatches of {minibatch_size} samples do not divide over "
                          f"{devices} devices")


def split(tree, mesh: Mesh, axis: int = 0):
    """Constrain every array leaf of `tree` to be split over the mesh along `axis`."""
    spec = P(*([None] * axis), DATA)
    return jax.tree_util.tree_map(lambda x: jax.lax.with_sharding_constraint(x, NamedSharding(mesh, spec)), tree)


def replicate(tree, mesh: Mesh):
    """Constrain every array leaf of `tree` to be held whole by every device."""
    return jax.tree_util.tree_map(lambda x: jax.lax.with_sharding_constraint(x, NamedSharding(mesh, P())), tree)


def is_writer() -> bool:
    """Whether this process writes the run folder (logs, checkpoints, reports): process 0 of a
    multi-process run, or the only process."""
    return jax.process_index() == 0


def to_host(tree):
    """`tree`'s arrays as numpy, on every process. One process: `jax.device_get`. Several: an
    array held whole by this process (replicated, or local) is copied; one split over processes is
    gathered (`process_allgather`, a collective: every process must call this with the same tree)."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    def get(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable and not x.is_fully_replicated:
            return np.asarray(multihost_utils.process_allgather(x, tiled=True))
        return np.asarray(x)

    return jax.tree_util.tree_map(get, tree)


def place_like(host, template):
    """`host` (numpy leaves, the whole global arrays) placed with the shardings of `template`'s
    leaves, each device taking its own slice; every process passes the same `host` (e.g. read from
    one checkpoint). Unlike `jax.device_put`, this needs no cross-process check of the values."""
    def put(x, t):
        x = np.asarray(x)
        return jax.make_array_from_callback(t.shape, t.sharding, lambda idx: x[idx])

    return jax.tree_util.tree_map(put, host, template)


def any_process(flag: bool) -> bool:
    """Whether `flag` is true on any process (a collective with several processes), so that every
    process stops at the same iteration: a time limit or a signal reaches them at different times."""
    if jax.process_count() == 1:
        return bool(flag)
    from jax.experimental import multihost_utils

    return bool(np.any(multihost_utils.process_allgather(np.int32(flag))))

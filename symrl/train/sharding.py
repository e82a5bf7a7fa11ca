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
(tests/test_sharding.py states the tolerance).

Multi-host: call ``jax.distributed.initialize()`` in every process before building the trainer;
`jax.devices()` then lists every host's devices and the same mesh spans them (``devices`` counts
global devices). Host-side logging reads replicated scalars, which every process holds.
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
    """A 1-D mesh over the first `devices` devices (0: all of them)."""
    avail = jax.devices()
    n = len(avail) if devices == 0 else devices
    if not 1 <= n <= len(avail):
        raise DeviceError(f"devices: {devices} requested, {len(avail)} {avail[0].platform} device(s) available")
    return Mesh(np.array(avail[:n]), (DATA,))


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

"""Child process of tests/train/test_sharding.py: jax must see 4 CPU devices from its start, so this runs
with XLA_FLAGS=--xla_force_host_platform_device_count=4 and prints one JSON line."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import conftest  # noqa: E402,F401  (the JAX compile cache)
import jax  # noqa: E402
import numpy as np  # noqa: E402

from symrl.envs import load  # noqa: E402
from symrl.train.config import TrainConfig  # noqa: E402
from symrl.train.loop import seed_keys  # noqa: E402
from symrl.train.sharding import DeviceError  # noqa: E402
from symrl.train.trainer import make_train  # noqa: E402

assert len(jax.devices()) == 4, jax.devices()
method, iterations = sys.argv[1], int(sys.argv[2])
env = load("toy-reach")
base = {"method": method, "num_envs": 16, "unroll_length": 16, "num_minibatches": 2, "num_epochs": 2}


def train(devices: int, seeds: int):
    tr = make_train(TrainConfig.from_spec(env.spec, {**base, "devices": devices}), env)
    state = tr.init_seeds(seed_keys(0, seeds))
    returns = []
    for _ in range(iterations):
        state, m = tr.step_seeds(state)
        returns.append(np.asarray(m.episode_return).tolist())
    return tr, state, returns


def max_diff(a, b):
    return max(float(np.max(np.abs(np.asarray(x) - np.asarray(y))))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


_, one, ret1 = train(1, 2)
tr4, four, ret4 = train(4, 2)
leaf = jax.tree_util.tree_leaves(four.env)[0]  # [seeds, envs, ...]
errors = {}
for bad in ({"num_envs": 18}, {"unroll_length": 1, "num_minibatches": 8}, {"devices": 5}):
    try:
        make_train(TrainConfig.from_spec(env.spec, {**base, "devices": 4, **bad}), env)
    except DeviceError as e:
        errors[json.dumps(bad)] = str(e)
print(json.dumps({
    "param_diff": max_diff(one.params, four.params),
    "obs_stats_rel_diff": max(float(np.max(np.abs(np.asarray(x) - np.asarray(y)) / (1.0 + np.abs(np.asarray(x)))))
                              for x, y in zip(jax.tree_util.tree_leaves(one.obs_stats),
                                              jax.tree_util.tree_leaves(four.obs_stats))),
    "return_diff": float(np.nanmax(np.abs(np.asarray(ret1) - np.asarray(ret4)))),
    "param_scale": max(float(np.max(np.abs(np.asarray(x)))) for x in jax.tree_util.tree_leaves(one.params)),
    "moved": max_diff(one.params, tr4.init_seeds(seed_keys(0, 2)).params),  # training changed the params
    "env_shards": [list(s.data.shape) for s in leaf.addressable_shards],
    "env_spec": str(leaf.sharding.spec),
    "param_spec": str(jax.tree_util.tree_leaves(four.params)[0].sharding.spec),
    "errors": errors,
}))

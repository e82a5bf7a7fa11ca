"""A trained policy out of a run folder: `load` gives a `Policy`, a pure function of raw observations.

    import symrl.policy
    pi = symrl.policy.load("runs/toy-reach-sym")        # seed 0 of the run's last checkpoint
    action = pi(obs)                                     # deterministic: the mean action, in [-1, 1]
    action = pi.sample(obs, jax.random.PRNGKey(0))       # stochastic, as the trainer samples

As brax's ``make_inference_fn`` does, the returned function holds everything between the env's
observation and the env's action: the observation normaliser (clip included), the method's mirror
structure (for ``sym`` and ``marl`` the base policy on s and on M_s s, merged by the joint table;
for ``emlp`` its equivariant layers) and the final clip to the actuators' [-1, 1] range. It is
the trainer's own computation (`symrl.train.rollout`): on the same observations it returns the
same actions, bit for bit on CPU.

`Policy.sample` and ``__call__`` are jittable and vmap over leading batch axes; `Policy.params`
and `Policy.obs_stats` are plain pytrees, so a policy can be closed over or passed as an argument.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

# jax is imported inside the functions that use it: `symrl --help` imports this package (for
# symrl.policy.command), and must neither pay for jax nor import it before `symrl.cli.compile_cache`.

CHECKPOINTS = {"last": "checkpoint.msgpack", "best": "best.msgpack"}
"""Which checkpoint of a run folder `load` reads: the last iteration's, or the best evaluation's."""


class PolicyError(ValueError):
    """A run folder or checkpoint that cannot give a policy: one line naming the file and why."""


@dataclasses.dataclass(frozen=True)
class Policy:
    """One seed's trained policy (see the module docstring)."""

    method: Any
    """The `symrl.methods.Method` that trained it (networks, mirror structure)."""
    params: Any
    obs_stats: Any
    spec: Any
    """The task's `symrl.symmetry.Spec`: observation blocks, joint table, operators."""
    run: dict
    """The run's config.json: task, method, seeds, seed, [train] config and [env] parameters."""
    seed_index: int
    checkpoint: Path
    iteration: int

    @property
    def task(self) -> str:
        return self.run["task"]

    @property
    def method_name(self) -> str:
        return self.method.name

    def __call__(self, obs):
        """The deterministic action: the policy mean through the method's `env_action`, clipped to
        [-1, 1] (the trainer's evaluation). [..., obs_dim] -> [..., act_dim]."""
        from symrl.train.rollout import deterministic_action

        return deterministic_action(self.method, self.params, self.obs_stats, obs)

    def sample(self, obs, key):
        """An action drawn as the trainer draws it during rollouts. [..., obs_dim] -> [..., act_dim]."""
        import jax.numpy as jnp

        dist = self.method.policy(self.params, self.obs_stats, obs)
        return jnp.clip(self.method.env_action(dist.sample(key)), -1.0, 1.0)

    def make_env(self, **overrides):
        """The run's environment: its task with the [env] parameters it trained with (``overrides``
        on top)."""
        from symrl.envs import load as load_env

        saved = dict(self.run.get("env") or {})
        return load_env(self.task, **{**{k: tuple(v) if isinstance(v, list) else v for k, v in saved.items()},
                                      **overrides})


def _checkpoint_path(path: Path, which: str) -> Path:
    if path.is_dir():
        if which not in CHECKPOINTS:
            raise PolicyError(f"checkpoint must be one of {sorted(CHECKPOINTS)}, got {which!r}")
        ckpt = path / CHECKPOINTS[which]
        if not ckpt.is_file():
            last = path / CHECKPOINTS["last"]
            if which == "best" and last.is_file():
                raise PolicyError(f"{path}: no {CHECKPOINTS['best']}: the run stopped before its first evaluation "
                                  f"(which writes it); use --checkpoint last for its {CHECKPOINTS['last']}")
            raise PolicyError(f"{path}: no {CHECKPOINTS[which]} (not a finished symrl run folder?)")
        return ckpt
    if path.is_file():
        return path
    raise PolicyError(f"{path}: no such run folder or checkpoint")


RUN_CONFIG = "config.json"
"""The run folder's record of the run (`symrl.train.loop.run_meta`), beside its checkpoints."""


def _check_run_config(ckpt: Path, run: dict) -> None:
    """The run folder's config.json, where there is one beside `ckpt`, must name the checkpoint's own
    task and method: the checkpoint's meta is what `load` uses, and an edited config.json would
    otherwise be ignored without a word."""
    import json

    cfg = ckpt.parent / RUN_CONFIG
    if not cfg.is_file():
        return
    try:
        saved = json.loads(cfg.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise PolicyError(f"{cfg}: not readable as JSON ({type(e).__name__}: {' '.join(str(e).split())[:200]})") \
            from None
    if not isinstance(saved, dict):
        raise PolicyError(f"{cfg}: not a symrl run's config.json (a JSON object)")
    for k in ("task", "method"):
        if k in saved and saved[k] != run[k]:
            raise PolicyError(f"{cfg} names {k} {saved[k]!r}, but {ckpt.name} beside it was trained with {k} "
                              f"{run[k]!r}: the checkpoint's own record decides what loads, so config.json must "
                              f"match it (train another run for another {k})")


def load(path, seed: int = 0, checkpoint: str = "last", spec=None, allow_spec_change: bool = False) -> Policy:
    """The policy of seed index `seed` in a run folder (``symrl train``'s ``--out``) or checkpoint file.

    `checkpoint`: "last" (``checkpoint.msgpack``) or "best" (``best.msgpack``: each seed's parameters
    at its best deterministic evaluation). `spec`: the task's spec (default: the registered
    ``tasks/<task>.toml`` of the run's task). A checkpoint records its spec's `symrl.symmetry.spec_hash`
    (runs before it did load as they are): a policy trained under another joint table or observation
    layout than `spec`'s is refused unless `allow_spec_change`, since shapes alone do not show a changed
    flip or permutation.

    Raises:
        PolicyError: one line naming the file: no run there, not a symrl checkpoint, another task
            than `spec`'s, a spec whose hash is not the one the policy was trained on, a config.json
            beside the checkpoint naming another task or method than the checkpoint, a seed the run
            does not have, or parameters whose shapes do not fit the task's network.
    """
    import jax
    import jax.numpy as jnp
    from flax import serialization

    from symrl.methods import group_operators, make_method
    from symrl.methods.networks import init_obs_stats
    from symrl.symmetry import SpecError, load_spec, spec_hash
    from symrl.train.checkpoint import CheckpointError, read_checkpoint

    ckpt = _checkpoint_path(Path(path), checkpoint)
    try:
        payload = read_checkpoint(ckpt)
        run, state = payload["meta"], payload["state"]
        raw_params, raw_stats = state["params"], state["obs_stats"]
        run["task"], run["method"], run["config"]
    except CheckpointError as e:
        raise PolicyError(str(e)) from None
    except (KeyError, TypeError) as e:
        raise PolicyError(f"{ckpt}: not a symrl checkpoint (no {e} in it)") from None
    _check_run_config(ckpt, run)
    if spec is None:
        spec = load_spec(run["task"], warn=False)
    elif run["task"] != spec.name:
        raise PolicyError(f"{ckpt}: a checkpoint of task {run['task']!r}, not {spec.name!r}")
    trained, now = run.get("spec_hash"), spec_hash(spec)
    if trained is not None and trained != now and not allow_spec_change:
        raise PolicyError(f"{ckpt}: trained on a different {spec.name} spec (hash {str(trained)[:12]}…, now "
                          f"{now[:12]}… in {spec.path}); pass --allow-spec-change to load it anyway")
    seeds = int(run.get("seeds", 1))
    if not 0 <= seed < seeds:
        raise PolicyError(f"{ckpt}: seed index {seed} out of range: the run has {seeds} seed(s)")
    config = run["config"]
    try:  # the (sub)group the run trained with (--group)
        ops = group_operators(spec, config.get("group"))
    except SpecError as e:
        raise PolicyError(f"{ckpt}: trained with --group {','.join(config['group'])}: {e}") from None
    method = make_method(run["method"], ops, **net_kwargs(config), mirror_coef=config.get("mirror_coef", 0.1))

    def one(template, sd, what):
        got = serialization.from_state_dict(template, sd)
        out = jax.tree_util.tree_map(lambda t, x: jnp.asarray(np.asarray(x)[seed]), template, got)
        for t, x in zip(jax.tree_util.tree_leaves(template), jax.tree_util.tree_leaves(out)):
            if np.shape(t) != np.shape(x):
                raise PolicyError(f"{ckpt}: {what} leaf of shape {np.shape(x)} where the {spec.name} "
                                  f"{run['method']} network has {np.shape(t)}")
        return out

    try:
        params = one(jax.eval_shape(method.init, jax.random.PRNGKey(0)), raw_params, "params")
        stats = one(init_obs_stats(ops.obs_dim), raw_stats, "obs_stats")
    except (ValueError, KeyError, IndexError) as e:
        if isinstance(e, PolicyError):
            raise
        raise PolicyError(f"{ckpt}: parameters do not fit the {spec.name} {run['method']} network "
                          f"({type(e).__name__}: {' '.join(str(e).split())})") from None
    iteration = run["best_iterations"][seed] if "best_iterations" in run else run.get("iteration", 0)
    return Policy(method, params, stats, spec, run, seed, ckpt, int(iteration))


NET_KEYS = ("actor_hidden", "critic_hidden", "activation", "init_log_std", "obs_clip", "fuse_mirror")
"""The [train] keys that shape a method's networks (what `make_method` takes besides the operators)."""


def net_kwargs(config: dict) -> dict:
    """`make_method`'s network arguments from a [train] table or a run's saved config."""
    return {k: tuple(config[k]) if isinstance(config[k], list) else config[k] for k in NET_KEYS if k in config}


__all__ = ["CHECKPOINTS", "NET_KEYS", "RUN_CONFIG", "Policy", "PolicyError", "load", "net_kwargs"]

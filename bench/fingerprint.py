"""Fingerprints of everything a refactor must leave bit-identical: every shipped spec (its parsed
content and operators), every registered env (reset, three steps, the mirrored state) and the final
trainer state of a few short trainings. Write them before a change and compare after:

    python bench/fingerprint.py --out /tmp/before.json
    ... change the code ...
    python bench/fingerprint.py --out /tmp/after.json --compare /tmp/before.json

On CPU, one process: every env compiles its reset and step once (about 20 minutes on 2 cores).
``--tasks a,b`` limits the envs; ``--no-train`` skips the trainings.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

TRAININGS = [("toy-reach", m) for m in ("ppo", "aug", "emlp", "marl", "sym", "mirror")] + [
    ("toy-reach-asym", "sym"), ("a1-locomotion", "sym"), ("bidex-lift-underarm", "marl")]


def digest(tree) -> str:
    """sha256 of a pytree's leaves (dtype, shape and bytes) in tree order."""
    h = hashlib.sha256()
    for leaf in jax.tree_util.tree_leaves(tree):
        a = np.asarray(leaf)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def spec_fingerprints() -> dict[str, str]:
    from symrl.symmetry.spec import load_spec, spec_files

    paper = sorted((spec_files()[0].parent / "paper").glob("*.toml"))
    out = {}
    for path in list(spec_files()) + paper:
        spec = load_spec(path, warn=False)
        # the warnings name the file by its path, which depends on the checkout
        warnings = tuple(w.replace(str(spec.path), path.name) for w in spec.warnings)
        content = repr((spec.name, spec.mode, spec.side_onehot, spec.joints, spec.obs, warnings, spec.train, spec.env,
                        spec.task))
        ops = spec.operators()
        dense = ops.dense()
        if ops.group_size == 2:  # a spec of one mirror: its group's matrices follow from these five
            dense = {k: dense[k] for k in ("M_s", "M_a", "M_split", "M_split_inv", "Mhat_a")}
        out[f"{path.parent.name}/{path.stem}"] = hashlib.sha256(content.encode()).hexdigest()[:16] + ":" + digest(
            (dense, ops.merge_weight, np.asarray(ops.onehot or (-1, -1))))
    return out


def env_fingerprint(name: str) -> str:
    from symrl.envs import registry

    env = registry.load(name)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.PRNGKey(7))
    parts = [state.obs, state.pipeline_state]
    actions = jax.random.uniform(jax.random.PRNGKey(3), (3, env.action_size), minval=-1.0, maxval=1.0)
    for a in actions:
        state = step(state, a)
        parts += [state.obs, state.reward, state.done, state.metrics]
    parts.append(jax.jit(env.mirror_state)(state).obs)
    return digest(parts)


def train_fingerprint(task: str, method: str) -> str:
    from symrl.envs import registry
    from symrl.train import TrainConfig, make_train

    env = registry.load(task)
    config = TrainConfig.from_spec(env.spec, {"method": method, "num_envs": 8, "unroll_length": 4,
                                              "num_minibatches": 2, "num_epochs": 2, "iterations": 2,
                                              "eval_envs": 2})
    trainer = make_train(config, env)
    state = trainer.init(jax.random.PRNGKey(11))
    rows = []
    for _ in range(config.iterations):
        state, metrics = trainer.step(state)
        rows.append(metrics)
    return digest((state.params, state.opt_state, state.obs_stats, state.value_stats, state.env, rows))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="JSON file to write")
    p.add_argument("--compare", help="an earlier --out file: list what differs, exit 1 if anything does")
    p.add_argument("--tasks", help="comma-separated envs (default: every registered one)")
    p.add_argument("--no-train", action="store_true", help="skip the trainings")
    args = p.parse_args(argv)
    from symrl.envs import registry

    out = {"specs": spec_fingerprints(), "envs": {}, "train": {}}
    tasks = args.tasks.split(",") if args.tasks else [n for n in registry.names() if not n.startswith("playground")]
    for name in tasks:
        out["envs"][name] = env_fingerprint(name)
        print(f"env {name}: {out['envs'][name]}", flush=True)
    if not args.no_train:
        for task, method in TRAININGS:
            if args.tasks and task not in tasks:
                continue
            out["train"][f"{task}/{method}"] = train_fingerprint(task, method)
            print(f"train {task}/{method}: {out['train'][f'{task}/{method}']}", flush=True)
    Path(args.out).write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    if not args.compare:
        return 0
    before = json.loads(Path(args.compare).read_text())
    # only what this run fingerprinted (--tasks, --no-train leave the rest out)
    diff = [f"{part}/{k}: {before[part].get(k)} -> {v}" for part in out for k, v in sorted(out[part].items())
            if before[part].get(k) != v]
    print("\n".join(diff) if diff else "identical: " + ", ".join(f"{len(v)} {k}" for k, v in out.items()))
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())

"""Shared test set-up: a JAX persistent compilation cache outside the repository.

XLA compile time dominates these tests on CPU. The cache (default ``~/.cache/symrl/jax``, or
``$SYMRL_JAX_CACHE``) lets repeated runs, and tests within one run that build identical programs
(test_train.py's CLI runs rebuild the trainers its other tests compiled), skip recompiling. Every
test passes with an empty cache, only slower.

The README's test command runs the files in two pytest-xdist workers (`-n 2 --dist loadfile`: a
file's tests stay in one process, so its lru_cached rollouts are built once). Both workers use the
one cache folder: JAX writes an entry without a lock, and an entry read while the other worker is
still writing it is incomplete: JAX reports the failed read as a warning and compiles instead.
On 2 cores with an empty cache the suite takes 13 min this way against 19 min in one process.
"""

import os
import sys
from pathlib import Path

import jax
import pytest

# The paper's robot models (tests/envs/test_paper_robots.py ...): MuJoCo Menagerie's text files and
# IsaacGymEnvs' humanoid, in the folder ``shared/`` beside the repository unless set already.
_SHARED = Path(__file__).resolve().parents[2] / "shared"
for _var, _dir in (("MENAGERIE_ROOT", _SHARED / "menagerie"), ("SYMRL_ISAACGYMENVS", _SHARED / "isaacgymenvs")):
    if _var not in os.environ and _dir.is_dir():
        os.environ[_var] = str(_dir)

# what several test folders import (planted specs, bad-input probes, child processes): tests/helpers/
sys.path.insert(0, str(Path(__file__).resolve().parent / "helpers"))

from symrl.cli import cache_dir

_CACHE = cache_dir()
if _CACHE:
    os.makedirs(_CACHE, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", _CACHE)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


# The fast tier, ``pytest -m "not slow"``: every test that compiles no MJX robot and runs no training
# process: the spec readers, the methods' and trainer's numbers on the toy task, metrics, pages, docs.
# These files are slow as a whole (each compiles MJX tasks, trainers or CLI runs: tens of seconds to
# minutes per file on 2 cores); a single slow test elsewhere carries ``@pytest.mark.slow``. The full
# suite stays CI's.
SLOW_FILES = frozenset({
    "test_a1.py", "test_anymal.py", "test_anymal_train.py", "test_audit_cli.py", "test_audit_fix.py",
    "test_audit_rollout.py", "test_bidex.py", "test_bimanual.py", "test_compare_runner.py", "test_group_training.py",
    "test_mjx_envs.py", "test_multihost.py", "test_notebooks.py", "test_op3.py", "test_paper_robots.py",
    "test_playground.py", "test_policy.py", "test_reliability.py", "test_sharding.py", "test_sim2sim.py",
    "test_train.py", "test_xla_cpu.py",
})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)

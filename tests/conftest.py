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

# what several test folders import (planted specs, bad-input probes, child processes, XLA options): tests/helpers/
sys.path.insert(0, str(Path(__file__).resolve().parent / "helpers"))

from xla_options import TEST_XLA_FLAGS

# before jax starts its CPU client (tests/helpers/xla_options.py says why)
if not os.environ.get("SYMRL_TEST_XLA_DEFAULTS"):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

import jax
import pytest

# The paper's robot models (tests/envs/test_paper_robots.py ...): MuJoCo Menagerie's text files and
# IsaacGymEnvs' humanoid, in the folder ``shared/`` beside the repository unless set already.
_SHARED = Path(__file__).resolve().parents[2] / "shared"
for _var, _dir in (("MENAGERIE_ROOT", _SHARED / "menagerie"), ("SYMRL_ISAACGYMENVS", _SHARED / "isaacgymenvs")):
    if _var not in os.environ and _dir.is_dir():
        os.environ[_var] = str(_dir)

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


# --- the README's `-n 2 --dist loadfile`: which worker runs what, in which order ------------------------------
#
# xdist hands each worker one file at a time, by default in order of decreasing test count, which left the heavy
# files of a few tests (test_playground, test_paper_robots) for the end, one worker computing while the other had
# nothing left. Here the files go out heaviest first (COST), and the files of each SHARED group go to one worker,
# one after the other: they build the same XLA programs, which the later files then read from the compilation
# cache (or from an lru_cache) instead of compiling them again, as happened when both workers compiled one
# program at the same time. A file not in COST counts half a second a test.

SHARED = (
    # toy-reach at tests/helpers/toy_small.py's size (ppo and sym, 2 seeds: notebook 02 too), and
    # a1-locomotion's ppo trainer at 64 envs, one seed (test_paper_robots, test_sim2sim's run, notebook 04)
    ("tests/compare/test_compare_runner.py", "tests/envs/test_paper_robots.py", "tests/policy/test_policy.py",
     "tests/policy/test_sim2sim.py", "tests/test_notebooks.py"),
    # test_a1 takes the two A1 tasks' rollouts from test_mjx_envs.rollouts (an lru_cache)
    ("tests/envs/test_a1.py", "tests/envs/test_mjx_envs.py"),
    # bimanual-lift's rollout-audit sampling program at 64 samples
    ("tests/audit/test_audit_fix.py", "tests/audit/test_audit_rollout.py"),
)
COST = {  # seconds of one file on the 2-core CPU with an empty compilation cache, roughly
    "tests/audit/test_audit_fix.py": 450, "tests/test_notebooks.py": 250, "tests/interop/test_playground.py": 225,
    "tests/envs/test_mjx_envs.py": 210, "tests/envs/test_paper_robots.py": 205, "tests/envs/test_bimanual.py": 185,
    "tests/compare/test_compare_runner.py": 180, "tests/train/test_reliability.py": 155,
    "tests/policy/test_sim2sim.py": 150, "tests/train/test_train.py": 140, "tests/policy/test_policy.py": 120,
    "tests/train/test_multihost.py": 120, "tests/audit/test_audit_cli.py": 85, "tests/envs/test_op3.py": 75,
    "tests/audit/test_audit_rollout.py": 60, "tests/envs/test_a1.py": 60, "tests/methods/test_methods.py": 45,
    "tests/train/test_sharding.py": 45, "tests/test_cli.py": 40, "tests/methods/test_core_values.py": 40,
    "tests/envs/test_toy_env.py": 35, "tests/policy/test_policy_guards.py": 30, "tests/envs/test_anymal_train.py": 100,
    "tests/methods/test_group_methods.py": 60, "tests/methods/test_group_training.py": 45,
    "tests/envs/test_anymal.py": 30,
}
_GROUP = {path: group[0] for group in SHARED for path in group}


def pytest_xdist_make_scheduler(config, log):
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class SharedHeaviestFirst(LoadFileScheduling):
        ordered = False

        def _split_scope(self, nodeid):
            path = super()._split_scope(nodeid)
            return _GROUP.get(path, path)

        def _assign_work_unit(self, node):
            if not self.ordered:  # the queue is complete when the first unit goes out
                def cost(unit):
                    files = {}
                    for nodeid in unit[1]:
                        path = nodeid.split("::", 1)[0]
                        files[path] = files.get(path, 0) + 1
                    return sum(COST.get(path, 0.5 * n) for path, n in files.items())

                units = sorted(self.workqueue.items(), key=cost, reverse=True)
                self.workqueue.clear()
                self.workqueue.update(units)
                self.ordered = True
            super()._assign_work_unit(node)

    return SharedHeaviestFirst(config, log)

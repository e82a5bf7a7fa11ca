"""The XLA options of the tests (tests/conftest.py sets `TEST_XLA_FLAGS` before jax starts).

The tests' programs run a few steps once, so compiling is what they cost: they compile for speed of
compilation, with no LLVM optimisation and no CPU fusion emitters. On 2 cores an a1-locomotion PPO trainer's
first iteration compiles in about 15 s this way against 45 s at XLA's defaults; each further iteration runs in
1.2 s against 0.3 s. The tests' child processes inherit the flags (tests/train/test_sharding.py and
test_multihost.py add their device count to them); SYMRL_TEST_XLA_DEFAULTS=1 runs the suite at XLA's defaults,
as users' programs compile.

A test whose claim holds for XLA's default compilation only (two different programs equal bit for bit, a
contact-rich rollout whose mirror image stays within a tolerance for 100 steps) compiles its programs with
`XLA_DEFAULTS` as `jax.jit(..., compiler_options=XLA_DEFAULTS)`, which override the flags for that program.
"""

TEST_XLA_FLAGS = ("--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true "
                  "--xla_cpu_use_fusion_emitters=false")
XLA_DEFAULTS = {"xla_backend_optimization_level": 3, "xla_llvm_disable_expensive_passes": False,
                "xla_cpu_use_fusion_emitters": True}
"""XLA's own defaults of the three options above (xla/debug_options_flags.cc)."""

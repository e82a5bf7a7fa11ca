"""bench/profile_iteration.py: ops are assigned to the trainer's named scopes through the compiled
module's op_name metadata, as a profile of one iteration reports them."""

import importlib.util
import re
import sys
from pathlib import Path

import jax
import jax.numpy as jnp

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
spec = importlib.util.spec_from_file_location("profile_iteration", ROOT / "bench" / "profile_iteration.py")
prof = importlib.util.module_from_spec(spec)
spec.loader.exec_module(prof)


def test_scope_of_reads_transformed_scope_names():
    assert prof.scope_of("jit(_step)/vmap(rollout)/while/body/closed_call/policy/MLP/Dense_1/dot_general") \
        == "rollout/policy"
    assert prof.scope_of("jit(_step)/vmap(rollout)/while/body/env_step/vmap()/step/forward/dot_general") \
        == "rollout/env_step"
    assert prof.scope_of("jit(_step)/vmap(update)/while/body/transpose(jvp(MLP))/Dense_1/dot_general") == "update"
    assert prof.scope_of("jit(_step)/vmap(update)/MjxSymEnv.reset/sub") == "update"  # not the scope "reset"
    assert prof.scope_of("jit(_step)/add") == "other"


def test_instruction_scopes_of_a_compiled_function():
    def f(x, w):
        with jax.named_scope("rollout"):
            with jax.named_scope("policy"):
                h = jnp.tanh(x @ w)
        with jax.named_scope("update"):
            return jnp.sum(jnp.sin(h @ w.T))

    x, w = jnp.ones((64, 32)), jnp.ones((32, 16))
    scopes = prof.instruction_scopes(jax.jit(f).lower(x, w).compile().as_text())
    assert {"rollout/policy", "update"} <= set(scopes.values())
    hlo = jax.jit(f).lower(x, w).compile().as_text()
    dots = [re.match(r"\s*(?:ROOT )?%?([\w.\-]+) =", line).group(1) for line in hlo.splitlines() if " dot(" in line]
    assert sorted(scopes[d] for d in dots) == ["rollout/policy", "update"]


def _plane(name, lines):
    from types import SimpleNamespace as NS

    return NS(name=name, lines=[NS(name=n, events=[NS(name=e, duration_ns=d, stats=st) for e, d, st in evs])
                                for n, evs in lines.items()])


def test_op_events_read_the_derived_line_or_else_the_kernels_that_name_their_op():
    stream = {"Stream #13(Compute)": [("loop_fusion_kernel", 2000, [("hlo_op", "fusion.3"), ("hlo_module", "m")]),
                                      ("loop_fusion_kernel_1", 1000, [("hlo_op", "fusion.3")]),
                                      ("memcpy", 500, [])],
              "XLA Modules": [("jit__step", 9000, [])]}
    # newer profilers: no derived "XLA Ops" line; the kernels are read, memcpy and the module event are not
    assert prof.op_events([_plane("/device:GPU:0", stream), _plane("/host:CPU", {"t": [("x", 1, [])]})]) == \
        [("fusion.3", 2e-6), ("fusion.3", 1e-6)]
    derived = {**stream, "XLA Ops": [("fusion.3", 2500, [("hlo_op", "fusion.3")]), ("copy.1", 400, [])]}
    assert prof.op_events([_plane("/device:GPU:0", derived)]) == [("fusion.3", 2.5e-6), ("copy.1", 4e-7)]
    cpu = _plane("/host:CPU", {"thread": [("fusion.1", 3000, [("hlo_op", "fusion.1")]), ("python", 7000, [])]})
    assert prof.op_events([cpu]) == [("fusion.1", 3e-6)]
    assert prof.describe_planes([_plane("/device:GPU:0", stream)]) == \
        "/device:GPU:0: Stream #13(Compute), XLA Modules"


def test_the_table_says_when_command_buffers_hide_the_ops_and_names_the_flags_it_ran_under(monkeypatch):
    row = {"method": "ppo", "num_envs": 8, "unroll": 4, "wall_s": 0.2,
           "scopes": {"rollout/env_step": 0.05, "other": 0.1},
           "top": [("command_buffer_7", "other", 0.1), ("cholesky.2", "rollout/env_step", 0.05)]}
    text = prof.markdown("toy-reach", [row], "python bench/profile_iteration.py")
    assert "| rollout/env_step | 50.0 (25%) |" in text and "| **on the device** | **150.0** (75%) |" in text
    assert "`command_buffer_N`" in text and "`XLA_FLAGS=--xla_gpu_enable_command_buffer=`" in text
    assert "command buffers" not in prof.markdown("toy-reach", [{**row, "top": row["top"][1:]}], "c")
    monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_enable_command_buffer=")
    assert prof.with_xla_flags("python x.py") == "XLA_FLAGS=--xla_gpu_enable_command_buffer= python x.py"
    monkeypatch.delenv("XLA_FLAGS")
    assert prof.with_xla_flags("python x.py") == "python x.py"

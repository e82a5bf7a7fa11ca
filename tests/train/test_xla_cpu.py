"""symrl's import-time XLA:CPU setting: batched Cholesky factors inside a scan, the pattern of MJX's
solver and implicit damping over vmapped envs, finish instead of deadlocking (they hung on 2 cores
with jaxlib 0.10.2 and XLA's default scheduler); a user's own XLA_FLAGS and the opt-out win."""

import os
import subprocess
import sys

import pytest

import symrl

# two independent batched factorisations per scan step, each fed by a parallel elementwise kernel
SCRIPT = """
import symrl, jax, jax.numpy as jnp
def body(carry, _):
    a, c = carry
    a2 = jnp.tanh(a * 1.0001 + 0.01 * jnp.sin(a))
    c2 = jnp.tanh(c * 0.9999 + 0.01 * jnp.cos(c))
    eye = 18.0 * jnp.eye(18)
    la = jnp.linalg.cholesky(a2 @ jnp.swapaxes(a2, -1, -2) + eye)
    lc = jnp.linalg.cholesky(c2 @ jnp.swapaxes(c2, -1, -2) + eye)
    return (a2 + 1e-3 * la, c2 + 1e-3 * lc), None
a = jax.random.normal(jax.random.PRNGKey(0), (320, 18, 18))
(x, y), _ = jax.jit(lambda a, c: jax.lax.scan(body, (a, c), None, length=50))(a, a + 1)
assert bool(jnp.isfinite(x).all() & jnp.isfinite(y).all())
print("done")
"""


def run(code: str, **env) -> subprocess.CompletedProcess:
    full = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "SYMRL_XLA_CPU_CONCURRENT")}
    return subprocess.run([sys.executable, "-c", code], env={**full, "JAX_PLATFORMS": "cpu", **env},
                          capture_output=True, text=True, timeout=120)


def test_batched_cholesky_in_a_scan_does_not_hang():
    try:
        r = run(SCRIPT)
    except subprocess.TimeoutExpired:
        pytest.fail("batched Cholesky inside a scan hung on XLA:CPU after `import symrl`")
    assert r.returncode == 0 and r.stdout.strip() == "done", r.stderr[-2000:]


@pytest.mark.parametrize("env, expected", [
    ({}, f"{symrl.XLA_CPU_SCHEDULER_FLAG}=false"),
    ({"XLA_FLAGS": "--xla_cpu_enable_fast_math=false"},
     f"--xla_cpu_enable_fast_math=false {symrl.XLA_CPU_SCHEDULER_FLAG}=false"),
    ({"XLA_FLAGS": f"{symrl.XLA_CPU_SCHEDULER_FLAG}=true"}, f"{symrl.XLA_CPU_SCHEDULER_FLAG}=true"),
    ({"SYMRL_XLA_CPU_CONCURRENT": "1"}, ""),
])
def test_xla_flags_after_import(env, expected):
    r = run("import os, symrl; print(os.environ.get('XLA_FLAGS', ''))", **env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == expected

"""The CLI's JAX compilation cache: on by default, in $SYMRL_JAX_CACHE, off when that is empty."""

import os
import subprocess
import sys

import pytest

PROBE = ("from symrl.cli import compile_cache; used = compile_cache(); import jax; "
         "print(used, jax.config.jax_compilation_cache_dir)")


def _probe(**env) -> list[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("SYMRL_JAX_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**base, **env}, capture_output=True, text=True, check=True)
    return out.stdout.split()


@pytest.mark.parametrize("env,used", [
    ({"SYMRL_JAX_CACHE": "{tmp}/c"}, "{tmp}/c"),
    ({"SYMRL_JAX_CACHE": ""}, "None"),
    ({"SYMRL_JAX_CACHE": "{tmp}/c", "JAX_COMPILATION_CACHE_DIR": "{tmp}/mine"}, "{tmp}/mine"),
])
def test_compile_cache_folder(tmp_path, env, used):
    env = {k: v.format(tmp=tmp_path) for k, v in env.items()}
    got, jax_dir = _probe(**env)
    assert got == used.format(tmp=tmp_path) and jax_dir == got
    if got != "None":
        assert os.path.isdir(got)


def test_version_is_the_crate_version(capsys):
    from symrl.cli import main

    import tomllib
    from pathlib import Path

    cargo = tomllib.loads((Path(__file__).resolve().parents[1] / "verify" / "Cargo.toml").read_text())
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"symrl {cargo['package']['version']}"


def test_mjx_import_prints_no_warp_lines():
    """Importing brax or mujoco.mjx through symrl drops mujoco.mjx's "Failed to import warp" lines
    (symrl runs MJX's jax implementation); SYMRL_SHOW_WARP=1 keeps them."""
    import importlib.util

    code = "import symrl.methods, mujoco.mjx"
    env = {k: v for k, v in os.environ.items() if k != "SYMRL_SHOW_WARP"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert "Failed to import" not in out.stdout + out.stderr
    if importlib.util.find_spec("warp") is None:  # without warp, mjx does print them
        shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                               env={**env, "SYMRL_SHOW_WARP": "1"})
        assert "Failed to import warp" in shown.stdout

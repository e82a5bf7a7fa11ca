"""The CLI's JAX compilation cache: on by default, in $SYMRL_JAX_CACHE, off when that is empty; bad input
found while building a task's env (a spec it refuses, a model file MuJoCo cannot parse): one line, exit 2;
a task of your own reached through SYMRL_IMPORT."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cli_errors import one_line_exit_2  # tests/helpers/, on sys.path by conftest.py

ROOT = Path(__file__).resolve().parents[1]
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


# --- a spec the env refuses, a model MuJoCo cannot parse: one line, exit 2 (issue 64) -------------

TRAIN_A1 = ["train", "a1-locomotion", "--method", "ppo", "--iterations", "1", "--num-envs", "8", "--no-progress"]


def test_train_on_a_spec_the_env_refuses_isone_line_exit_2(tmp_path, monkeypatch, capsys):
    """a1-locomotion's spec with its two front legs' sides swapped: the env's refusal (a SpecError)
    names the spec, its first rows and the fix, in one line; no run folder is written."""
    from symrl.symmetry import standalone_text

    text = standalone_text("a1-locomotion")  # the robot's joint rows written in, to edit here
    for name, old, new in (("FL", "L", "R"), ("FR", "R", "L")):
        for link in ("hip", "thigh", "calf"):
            text = text.replace(f'name = "{name}_{link}"\nside = "{old}"', f'name = "{name}_{link}"\nside = "{new}"')
    tasks = tmp_path / "tasks"
    tasks.mkdir()
    (tasks / "a1-locomotion.toml").write_text(text)
    monkeypatch.setenv("SYMRL_TASKS", str(tasks))
    line = (f"error: {tasks / 'a1-locomotion.toml'}: joints: 6 rows disagree with the model's kinematics "
            "(FL_hip: spec side=R, kinematics side=L; FL_thigh: spec side=R, kinematics side=L; FL_calf: "
            "spec side=R, kinematics side=L; and 3 more); `symrl audit a1-locomotion --fix` writes the "
            "derived table")
    assert one_line_exit_2([*TRAIN_A1, "--out", str(tmp_path / "run")], capsys) == line
    assert not (tmp_path / "run").exists()
    compare = ["compare", "a1-locomotion", "--methods", "ppo", "--seeds", "1", "--iterations", "1", "--num-envs", "8",
               "--no-progress", "--out", str(tmp_path / "cmp")]
    assert one_line_exit_2(compare, capsys) == line  # compare's ValueError handler must not take it (exit 1)


def test_a_model_file_mujoco_cannot_parse_is_one_line_naming_file_and_line(tmp_path, monkeypatch, capsys):
    """Menagerie's unitree_a1/a1.xml cut off inside line 77 (a copy under a temporary
    MENAGERIE_ROOT): `symrl audit` and `symrl train` say the file and the line, in one line (MuJoCo's
    own message names only scene.xml's include, over four lines)."""
    import shutil

    from symrl.audit.rollout import _env_of_spec_text
    from symrl.envs import a1

    root = tmp_path / "menagerie"
    shutil.copytree(Path(os.environ["MENAGERIE_ROOT"]) / "unitree_a1", root / "unitree_a1")
    xml = root / "unitree_a1" / "a1.xml"
    xml.write_text(xml.read_text()[:3000])
    assert xml.read_text().count("\n") == 76
    monkeypatch.setenv("MENAGERIE_ROOT", str(root))
    # built from the shipped files by an earlier test of this process: the model, and the audit's env of the spec
    a1.make_model.cache_clear()
    _env_of_spec_text.cache_clear()
    try:
        want = (f"error: {xml}: line 77: MuJoCo cannot parse it: XML syntax error XML_ERROR_PARSING_ATTRIBUTE in "
                f"element 'geom' (included from {root / 'unitree_a1' / 'scene.xml'} line 2)")
        assert one_line_exit_2(["audit", "a1-locomotion", "--samples", "16"], capsys) == want
        assert one_line_exit_2([*TRAIN_A1, "--out", str(tmp_path / "run")], capsys) == want
    finally:
        a1.make_model.cache_clear()
        _env_of_spec_text.cache_clear()


def test_parse_errors_in_an_included_file_name_it_and_its_line(tmp_path):
    """MuJoCo reports a schema or value error in an included file at "line 0" of no file: the
    loader finds the included file and the line (of a1.xml, included by scene.xml)."""
    import shutil

    from symrl.envs.assets import ModelParseError, mjcf_spec
    from symrl.symmetry import SpecError

    src = Path(os.environ["MENAGERIE_ROOT"]) / "unitree_a1"
    cases = [  # (edit of a1.xml, the line, the problem)
        (lambda t: t.replace("<geom ", '<geom foo="1" ', 1), 8, "Schema violation: unrecognized attribute: 'foo'"),
        (lambda t: t.replace('name="FR_hip"', 'name="FL_hip"', 1), 109, "repeated name 'FL_hip' in body"),
    ]
    for k, (edit, line, problem) in enumerate(cases):
        d = tmp_path / str(k)
        shutil.copytree(src, d)
        (d / "a1.xml").write_text(edit((d / "a1.xml").read_text()))
        with pytest.raises(ModelParseError) as e:
            mjcf_spec(d / "scene.xml")
        assert isinstance(e.value, SpecError) and "\n" not in str(e.value)
        assert str(e.value).startswith(f"{d / 'a1.xml'}: line {line}: MuJoCo cannot parse it: ") and problem in str(
            e.value), str(e.value)
    (d / "a1.xml").unlink()  # an include that names no file: the include's own line
    with pytest.raises(ModelParseError, match=re.escape(f"{d / 'scene.xml'}: line 2: MuJoCo cannot parse it: "
                                                        f"cannot open the included file {d / 'a1.xml'}")):
        mjcf_spec(d / "scene.xml")


@pytest.mark.slow  # a short training through the CLI
def test_a_task_of_your_own_reaches_every_command_through_symrl_import(tmp_path, monkeypatch, capsys):
    """A spec outside tasks/ and an env class with `spec_path`, registered by a module that
    SYMRL_IMPORT names: `symrl audit NAME` and `symrl train NAME` find both by the task's name."""
    from symrl.cli import main
    from symrl.envs import REGISTRY
    from symrl.symmetry.spec import REGISTERED_SPECS, standalone_text

    spec = tmp_path / "my-reach.toml"
    toy = standalone_text("toy-reach")  # with the robot's rows: the spec stands alone in tmp_path
    spec.write_text(toy.replace('name = "toy-reach"', 'name = "my-reach"', 1))
    module = tmp_path / "my_reach.py"
    module.write_text(f"from symrl.envs import register\nfrom symrl.envs.toy import ToyReach\n\n\n"
                      f"class MyReach(ToyReach):\n    spec_name = 'my-reach'\n    spec_path = {str(spec)!r}\n\n\n"
                      "register('my-reach', MyReach)\n")
    monkeypatch.setenv("SYMRL_IMPORT", str(module))
    monkeypatch.setitem(REGISTRY, "my-reach", None)  # undone after the test, as is what the module adds
    monkeypatch.setitem(REGISTERED_SPECS, "my-reach", spec)
    assert main(["audit", "my-reach", "--static"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"my-reach ({spec}): symmetric") and out.endswith("1/1 specs pass\n")
    assert main(["train", "my-reach", "--method", "sym", "--iterations", "1", "--num-envs", "8", "--no-progress",
                 "--out", str(tmp_path / "run")]) == 0
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["task"] == "my-reach"
    monkeypatch.setenv("SYMRL_IMPORT", str(tmp_path / "missing.py"))
    err = one_line_exit_2(["audit", "my-reach", "--static"], capsys)
    missing = tmp_path / "missing.py"
    assert err == f"error: SYMRL_IMPORT: {missing}: FileNotFoundError: no file {missing}"

"""symrl.symmetry: spec reading, operators, and their agreement with the Rust reader."""

import re
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.symmetry import (
    SpecError, SpecWarning, load_spec, merge_action, mirror_act, mirror_obs, spec_files, split_action, standalone_text,
    swap_onehot,
)

SPECS = spec_files()
CENTRAL_PATH = Path(__file__).resolve().parents[1] / "data" / "central.toml"  # the Rust tests read it too
CENTRAL = CENTRAL_PATH.read_text()


def test_every_shipped_spec_loads():
    assert any(p.stem == "toy-reach" for p in SPECS)
    for path in SPECS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SpecWarning)
            spec = load_spec(path)
        ops = spec.operators()
        assert ops.obs_dim == spec.obs_dim and ops.act_dim == spec.act_dim


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_operators_are_involutions(path):
    ops = load_spec(path, warn=False).operators()
    d = ops.dense()
    for key in ("M_s", "M_a"):
        m = d[key]
        np.testing.assert_array_equal(m @ m, np.eye(len(m)), err_msg=key)
    # eq. 3: M_a = M_split^-1 ∘ swap(M̂_a^-1, M̂_a) ∘ M_split
    h = len(d["Mhat_a"])  # the joint table's own halves (for a spec of several mirrors, not the base joints)
    z = np.zeros((h, h))
    swap = np.block([[z, np.linalg.inv(d["Mhat_a"])], [d["Mhat_a"], z]])
    np.testing.assert_allclose(d["M_split_inv"] @ swap @ d["M_split"], d["M_a"], atol=1e-12)


def test_toy_reach_operators():
    spec = load_spec("toy-reach")
    ops = spec.operators()
    # joints: left_shoulder, left_elbow, right_shoulder, right_elbow, all rotations about z (F = -1)
    np.testing.assert_array_equal(ops.act_perm, [2, 3, 0, 1])
    np.testing.assert_array_equal(ops.act_sign, [-1, -1, -1, -1])
    np.testing.assert_array_equal(ops.left, [0, 1])
    np.testing.assert_array_equal(ops.right, [2, 3])
    assert ops.onehot == (spec.obs_dim - 2, spec.obs_dim - 1)
    tl, tr = spec.block_slice("target_l"), spec.block_slice("target_r")
    s = np.arange(spec.obs_dim, dtype=np.float32) + 1
    m = np.asarray(mirror_obs(s, ops))
    np.testing.assert_array_equal(m[tl], s[tr] * np.array([1, -1]))
    np.testing.assert_array_equal(m[-2:], s[-2:][::-1])


def test_mirror_functions_batched_and_jitted():
    ops = load_spec("toy-reach").operators()
    x = jax.random.normal(jax.random.PRNGKey(0), (3, 5, ops.obs_dim))
    a = jax.random.normal(jax.random.PRNGKey(1), (3, 5, ops.act_dim))
    mo = jax.jit(lambda x: mirror_obs(x, ops))
    ma = jax.jit(lambda a: mirror_act(a, ops))
    np.testing.assert_array_equal(mo(mo(x)), x)
    np.testing.assert_array_equal(ma(ma(a)), a)
    np.testing.assert_allclose(mo(x), x @ ops.dense()["M_s"].T.astype(np.float32), atol=1e-6)


def test_split_merge_and_central_joint():
    spec = load_spec(CENTRAL_PATH)
    ops = spec.operators()
    np.testing.assert_array_equal(ops.left, [0, 1, 3])   # waist (virtual left copy), l_hip, l_knee
    np.testing.assert_array_equal(ops.right, [0, 2, 4])  # waist (virtual right copy), r_hip, r_knee
    a = jnp.array([0.3, -0.7, 0.2, 0.5, -0.1])
    a_l, a_r = split_action(a, ops)
    np.testing.assert_allclose(merge_action(a_l, a_r, ops), a)
    # two different virtual commands for the waist become their mean
    np.testing.assert_allclose(merge_action(jnp.array([1.0, 0.5, 0.1]), jnp.array([0.0, 0.25, 0.3]), ops),
                               [0.5, 0.5, 0.25, 0.1, 0.3])
    # omega (entries 5-7) is a pseudovector: x and z flip; the one-hot is appended and swaps
    s = jnp.arange(1.0, spec.obs_dim + 1)
    np.testing.assert_allclose(mirror_obs(s, ops)[5:8], [-6.0, 7.0, -8.0])
    np.testing.assert_allclose(swap_onehot(s, ops)[-2:], [12.0, 11.0])


def test_asymmetric_mode_does_not_permute_extrinsic(tmp_path):
    src = standalone_text("toy-reach").replace('mode = "symmetric"', 'mode = "asymmetric"')
    p = tmp_path / "asym.toml"
    p.write_text(src)
    spec = load_spec(p)
    ops = spec.operators()
    tl = spec.block_slice("target_l")
    np.testing.assert_array_equal(ops.obs_perm[tl], np.arange(tl.start, tl.stop))  # eq. 9: flip only
    np.testing.assert_array_equal(ops.obs_sign[tl], [1, -1])
    tip = spec.block_slice("tip_l")  # intrinsic blocks still swap sides
    assert ops.obs_perm[tip.start] == spec.block_slice("tip_r").start


def test_known_inconsistency_is_a_warning(tmp_path):
    src = CENTRAL.replace('name = "central"', 'name = "central"\ntotal_obs = 5') + """
[[known_inconsistencies]]
field = "task.total_obs"
printed = 5
used = 10
note = "printed total does not add up"
"""
    p = tmp_path / "k.toml"
    p.write_text(src)
    with pytest.warns(SpecWarning, match="task.total_obs: printed 5, using 10"):
        spec = load_spec(p)
    assert spec.obs_dim == 12
    p.write_text(src.replace("[[known_inconsistencies]]", "[[other]]"))
    with pytest.raises(SpecError, match=r"task.total_obs: printed 5 but the blocks sum to 10 \(not listed"):
        load_spec(p)


def test_unknown_task_lists_valid_names():
    with pytest.raises(SpecError, match="no spec named 'nope'; valid: .*toy-reach"):
        load_spec("nope")


def test_python_and_rust_dense_operators_agree():
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    for path in SPECS:
        py = load_spec(path, warn=False).operators().dense()
        rs = _verify.dense_operators(str(path))
        for key in ("M_s", "M_a", "M_split", "M_split_inv", "Mhat_a", "G_M_s", "G_M_a", "parts", "part_sign",
                    "merge_weight"):
            np.testing.assert_array_equal(py[key], np.asarray(rs[key]), err_msg=f"{path.name}: {key}")


def test_empty_obs_list_is_rejected_by_both_readers(tmp_path):
    head = CENTRAL.split("[[obs]]")[0]
    p = tmp_path / "no_obs.toml"
    p.write_text("obs = []\n" + head)  # a root key: before the first table
    with pytest.raises(SpecError, match="^" + re.escape(f"{p}: obs: the observation list is empty")) as e:
        load_spec(p)
    assert "\n" not in str(e.value)
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    with pytest.raises(_verify.SpecError, match="^" + re.escape(f"{p}: obs: ")):
        _verify.static_audit(str(p))


# --- robot files (tasks/robots/<robot>.toml) ---------------------------------------------------------------

DATA = Path(__file__).resolve().parents[1] / "data"
TWIN_JOINTS = """
[[joints]]
to = "waist"
name = "waist"
flip = -1
side = "L+R"
[[joints]]
to = "r_hip"
name = "l_hip"
flip = 1
side = "L"
[[joints]]
to = "l_hip"
name = "r_hip"
flip = 1
side = "R"
[[joints]]
to = "r_knee"
name = "l_knee"
flip = -1
side = "L"
[[joints]]
to = "l_knee"
name = "r_knee"
flip = -1
side = "R"
"""


def _obs(**fields):
    """An [[obs]] block written out by hand: strings quoted, booleans in lower case, numbers and lists as they are."""
    def value(v):
        return f'"{v}"' if isinstance(v, str) else str(v).lower() if isinstance(v, bool) else str(v)
    return "[[obs]]\n" + "".join(f"{k} = {value(v)}\n" for k, v in fields.items())


# The blocks of tests/data/robots/twin.toml, written out.
TWIN_OBS = {
    "q": _obs(name="q", kind="intrinsic", dim=5, joints=True),
    "qdot": _obs(name="qdot", kind="intrinsic", dim=5, joints=True),
    "omega": _obs(name="omega", kind="intrinsic", dim=3, flip=[0, 2]),
    "f_l": _obs(name="f_l", kind="intrinsic", dim=6, flip=[1], flip_period=3, to="f_r"),
    "f_r": _obs(name="f_r", kind="intrinsic", dim=6, flip=[1], flip_period=3, to="f_l"),
    "a_prev": _obs(name="a_prev", kind="intrinsic", dim=5, joints=True),
}
# The two specs of tests/data/robots/twin.toml as they would be written without it, by hand.
TWIN_INLINE = {
    "twin-walk": '[task]\nname = "twin-walk"\nmode = "symmetric"\ntotal_obs = 29\ntotal_act = 5\n' + TWIN_JOINTS
    + "\n" + "".join(TWIN_OBS[b] for b in ("q", "qdot", "omega"))
    + _obs(name="goal", kind="extrinsic", dim=2, flip=[1]) + TWIN_OBS["f_l"] + TWIN_OBS["f_r"]
    + _obs(name="cmd_l", kind="extrinsic", dim=1, to="cmd_r") + _obs(name="cmd_r", kind="extrinsic", dim=1, to="cmd_l")
    + "[train]\nnum_envs = 8\n",
    "twin-carry": '[task]\nname = "twin-carry"\nmode = "asymmetric"\nside_onehot = false\ntotal_obs = 24\n'
    + TWIN_JOINTS + "\n" + _obs(name="box", kind="extrinsic", dim=3, flip=[1])
    + "".join(TWIN_OBS[b] for b in ("f_r", "f_l", "q", "a_prev")) + """[[known_inconsistencies]]
field = "task.total_obs"
printed = 24
used = 25
note = "a printed total kept as printed"
""",
}


def _same_content(a, b):
    for f in ("name", "mode", "side_onehot", "joints", "obs", "train", "env", "task"):
        assert getattr(a, f) == getattr(b, f), f
    assert [w.split(": ", 1)[1] for w in a.warnings] == [w.split(": ", 1)[1] for w in b.warnings]


@pytest.mark.parametrize("task", sorted(TWIN_INLINE))
def test_a_robot_file_shared_by_two_specs_gives_the_inline_operators(task, tmp_path):
    """twin-walk and twin-carry take the joints and blocks of tests/data/robots/twin.toml, in orders of
    their own: each reads as the spec written out by hand, and builds the same operators in both readers."""
    inline = tmp_path / f"{task}.toml"
    inline.write_text(TWIN_INLINE[task])
    spec, want = load_spec(DATA / f"{task}.toml", warn=False), load_spec(inline, warn=False)
    _same_content(spec, want)
    assert (spec.robot, spec.robot_file, want.robot) == ("twin", str(DATA / "robots" / "twin.toml"), None)
    assert "robot" not in spec.task
    ops, dense = spec.operators(), spec.operators().dense()
    for k, m in want.operators().dense().items():
        np.testing.assert_array_equal(dense[k], m, err_msg=k)
    # pinned: waist on the plane (F = -1, both halves), hips swap (F = +1), knees swap (F = -1)
    np.testing.assert_array_equal(ops.act_perm, [0, 2, 1, 4, 3])
    np.testing.assert_array_equal(ops.act_sign, [-1, 1, 1, -1, -1])
    np.testing.assert_array_equal(ops.left, [0, 1, 3])
    np.testing.assert_array_equal(ops.right, [0, 2, 4])
    fl, fr = spec.block_slice("f_l"), spec.block_slice("f_r")
    np.testing.assert_array_equal(ops.obs_perm[fl], np.arange(fr.start, fr.stop))
    np.testing.assert_array_equal(ops.obs_sign[fl], [1, -1, 1, 1, -1, 1])
    q = spec.block_slice("q")
    np.testing.assert_array_equal(ops.obs_perm[q] - q.start, [0, 2, 1, 4, 3])
    assert [b.name for b in spec.obs][:2] == (["q", "qdot"] if task == "twin-walk" else ["box", "f_r"])
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    rs = _verify.dense_operators(str(DATA / f"{task}.toml"))
    for k, m in dense.items():
        np.testing.assert_array_equal(np.asarray(rs[k]), m, err_msg=k)
    # written out, the spec needs no robot file and reads the same
    text = standalone_text(DATA / f"{task}.toml")
    assert "robot =" not in text and "use =" not in text
    alone = tmp_path / "alone" / f"{task}.toml"
    alone.parent.mkdir()
    alone.write_text(text)
    _same_content(load_spec(alone, warn=False), want)


def _twin(tmp_path, spec_edit=None, robot_edit=None, name="twin-walk"):
    """A copy of tests/data's twin-walk (or `name`) and its robot in tmp_path, each edited by a function."""
    (tmp_path / "robots").mkdir(exist_ok=True)
    robot = (DATA / "robots" / "twin.toml").read_text()
    (tmp_path / "robots" / "twin.toml").write_text(robot_edit(robot) if robot_edit else robot)
    spec = (DATA / f"{name}.toml").read_text()
    p = tmp_path / f"{name}.toml"
    p.write_text(spec_edit(spec) if spec_edit else spec)
    return p, tmp_path / "robots" / "twin.toml"


_BLOCKS = "q, qdot, omega, f_l, f_r, a_prev"
ROBOT_ERRORS = {  # case: (spec edit, robot edit, which file the line names, field, problem with {robot} for its path)
    "missing robot file": (lambda s: s.replace('robot = "twin"', 'robot = "nope"'), None, "spec", "task.robot",
                           "robot file {robots}/nope.toml not found; robots there: twin"),
    "not a robot name": (lambda s: s.replace('robot = "twin"', 'robot = "../twin"'), None, "spec", "task.robot",
                         "'../twin' is not a robot name (letters, digits, '_', '-' and '.', not starting with '.': "
                         "the stem of robots/<name>.toml)"),
    "robot.name of another robot": (None, lambda r: r.replace('name = "twin"', 'name = "triplet"'), "spec",
                                    "task.robot", "{robot} is robot 'triplet' (its robot.name), not 'twin'"),
    "unknown block": (lambda s: s.replace('use = "omega"', 'use = "omega2"'), None, "spec", "obs[2].use",
                      f"no block 'omega2' in {{robot}} (its blocks: {_BLOCKS})"),
    "block taken twice": (lambda s: s.replace('use = "qdot"', 'use = "q"'), None, "spec", "obs[1].use",
                          "block 'q' of {robot} is already obs[0]"),
    "a field beside use": (lambda s: s.replace('use = "omega"', 'use = "omega"\ndim = 3'), None, "spec", "obs[2].dim",
                           "not allowed beside use (the row is the robot's block, as the robot file defines it)"),
    "partner not taken": (lambda s: s.replace('[[obs]]\nuse = "f_r"\n', ''), None, "spec", "obs[4].use",
                          "block 'f_l' of {robot} maps to 'f_r', which the spec does not take "
                          "(add an [[obs]] row use = 'f_r')"),
    "own block named like the robot's": (lambda s: s.replace('name = "goal"', 'name = "a_prev"'), None, "spec",
                                         "obs[3].name", "'a_prev' is a block of {robot}: take it with use = 'a_prev', "
                                                        "or name this one otherwise"),
    "use without a robot": (lambda s: s.replace('robot = "twin"\n', '') + TWIN_JOINTS, None, "spec", "obs[0].use",
                            "the spec names no robot (task.robot) to take block 'q' from"),
    "the spec also defines joints": (lambda s: s + '\n[[joints]]\nname = "waist"\nside = "L+R"\nflip = -1\n'
                                                   'to = "waist"\n', None, "spec", "joints",
                                     "the joint table is the robot's, in {robot}: a spec that names a robot "
                                     "(task.robot) lists no [[joints]]"),
    "malformed robot file: a flip": (None, lambda r: r.replace('flip = 1\nto = "r_hip"', 'flip = 2\nto = "r_hip"'),
                                     "robot", "joints[1].flip", "must be 1 or -1, got 2"),
    "malformed robot file: an unknown table": (None, lambda r: r.replace("[robot]\n", "[model]\n"), "robot",
                                               "model", "unknown table; a robot file holds [robot], [[joints]] and "
                                                        "[[obs]]"),
    "malformed robot file: no [robot]": (None, lambda r: r.split("[robot]")[0] + r[r.index("[[joints]]"):], "robot",
                                         "robot", "missing table [robot]"),
    "malformed robot file: a block's partner": (None, lambda r: r.replace('to = "f_l"', 'to = "q"'), "robot",
                                                "obs[4].to", "block 'q' has dim 5, 'f_r' has dim 6"),
    "malformed robot file: a joint-indexed dim": (None, lambda r: r.replace("dim = 5\nkind = \"intrinsic\"\njoints = "
                                                                          "true\n\n[[obs]]\nname = \"qdot\"",
                                                                          "dim = 4\nkind = \"intrinsic\"\njoints = "
                                                                          "true\n\n[[obs]]\nname = \"qdot\""),
                                                  "robot", "obs[0].dim", "joint-indexed block has dim 4 but the joint "
                                                  "list has 5 entries (a robot file lists no known_inconsistencies)"),
}


@pytest.mark.parametrize("case", sorted(ROBOT_ERRORS))
def test_a_bad_robot_or_use_is_one_line_naming_the_files_in_both_readers(case, tmp_path):
    spec_edit, robot_edit, named, field, problem = ROBOT_ERRORS[case]
    p, robot = _twin(tmp_path, spec_edit, robot_edit)
    want = f"{p if named == 'spec' else robot}: {field}: " + problem.format(robot=robot, robots=robot.parent)
    with pytest.raises(SpecError) as e:
        load_spec(p, warn=False)
    assert str(e.value) == want
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    with pytest.raises(_verify.SpecError) as e:
        _verify.static_audit(str(p))
    assert str(e.value) == want


def test_malformed_robot_toml_and_a_robot_file_read_as_a_spec_name_the_robot_file(tmp_path):
    p, robot = _twin(tmp_path, robot_edit=lambda r: r.replace("[[obs]]", "[[obs]", 1))
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    for read, error in ((lambda f: load_spec(f, warn=False), SpecError), (_verify.static_audit, _verify.SpecError)):
        with pytest.raises(error, match="^" + re.escape(f"{robot}: toml: ")) as e:
            read(str(p))
        assert "\n" not in str(e.value)
        with pytest.raises(error) as e:
            read(str(DATA / "robots" / "twin.toml"))
        assert str(e.value) == (f"{DATA / 'robots' / 'twin.toml'}: task: missing: this is a robot file ([robot]), "
                                "which a spec names in task.robot")


def test_shipped_robots_are_written_once_and_shared():
    """Each robot file in tasks/robots/ is named after itself and used by two or more shipped specs; a
    spec with a robot written out stands alone and reads the same (the paper's transcriptions name none)."""
    robots = sorted((SPECS[0].parent / "robots").glob("*.toml"))
    assert {r.stem for r in robots} >= {"shadow-hands", "a1", "op3", "toy-arms"}
    assert not any(p.parent.name == "robots" for p in SPECS)
    users: dict[str, list[str]] = {}
    for path in SPECS:
        spec = load_spec(path, warn=False)
        if spec.robot is None:
            assert standalone_text(path) == path.read_text()
            continue
        assert path.parent.name != "paper", path
        users.setdefault(spec.robot_file, []).append(spec.name)
        text = standalone_text(path)
        assert "\nrobot = " not in text and "\nuse = " not in text
    assert sorted(users) == [str(r) for r in robots]
    assert all(len(u) >= 2 for u in users.values()), users
    assert len(users[str(robots[0].parent / "shadow-hands.toml")]) == 7

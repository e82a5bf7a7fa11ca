"""symrl.symmetry: spec reading, operators, and their agreement with the Rust reader."""

import re
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from symrl.symmetry import (
    SpecError, SpecWarning, load_spec, merge_action, mirror_act, mirror_obs, spec_files, split_action, swap_onehot,
)

SPECS = spec_files()
CENTRAL_PATH = Path(__file__).parent / "data" / "central.toml"  # the Rust tests read it too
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
    h = ops.half_dim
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
    text = load_spec("toy-reach").path
    src = open(text).read().replace('mode = "symmetric"', 'mode = "asymmetric"')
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
        for key in ("M_s", "M_a", "M_split", "M_split_inv", "Mhat_a"):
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

"""Specs with several generators (docs/spec.md, "Several generators"): the K4 toy of tests/helpers/k4_toy.py
(four one-joint legs and a waist), its group's operators against the matrices written out there by hand,
the base policy's parts, the subgroup of one mirror, and the one-line errors of both readers."""

from __future__ import annotations

import numpy as np
import pytest
from k4_toy import ACT, K4, OBS

from symrl.symmetry import SpecError, load_spec, merge_parts, spec_hash, transform_act, transform_obs

@pytest.fixture
def k4(tmp_path):
    p = tmp_path / "k4-toy.toml"
    p.write_text(K4)
    return p


def test_the_group_of_two_mirrors_is_the_hand_written_k4(k4):
    spec = load_spec(k4)
    assert [g.name for g in spec.generators] == ["left-right", "front-hind"]
    assert spec.group_size == 4 and spec.obs_dim == 16
    ops = spec.operators()
    for e, (perm, sign) in enumerate(ACT):
        np.testing.assert_array_equal(ops.group_act_perm[e], perm, err_msg=f"M_a(g_{e})")
        np.testing.assert_array_equal(ops.group_act_sign[e], sign, err_msg=f"M_a(g_{e})")
    for e, (perm, sign) in enumerate(OBS):
        np.testing.assert_array_equal(ops.group_obs_perm[e], perm, err_msg=f"M_s(g_{e})")
        np.testing.assert_array_equal(ops.group_obs_sign[e], sign, err_msg=f"M_s(g_{e})")
    # generator 0's operators are the ones a spec of one mirror has
    np.testing.assert_array_equal(ops.obs_perm, OBS[1][0])
    np.testing.assert_array_equal(ops.act_sign, ACT[1][1])
    assert ops.onehot == (12, 13, 14, 15)
    d = ops.dense()
    for e in range(4):  # closed: g_e g_c = g_{e xor c}
        for c in range(4):
            np.testing.assert_array_equal(d["G_M_s"][e] @ d["G_M_s"][c], d["G_M_s"][e ^ c])
            np.testing.assert_array_equal(d["G_M_a"][e] @ d["G_M_a"][c], d["G_M_a"][e ^ c])


def test_the_base_policy_drives_one_leg_and_the_waist(k4):
    ops = load_spec(k4).operators()
    np.testing.assert_array_equal(ops.left, [0, 4])  # L or L+R under both mirrors: fl and the waist
    np.testing.assert_array_equal(ops.part_index, [[0, 4], [1, 4], [2, 4], [3, 4]])
    np.testing.assert_array_equal(ops.part_sign, [[1, 1], [1, -1], [-1, -1], [-1, 1]])
    np.testing.assert_array_equal(ops.merge_weight, [1, 1, 1, 1, 0.25])  # four copies of the waist
    parts = np.array([[0.1, 0.5], [0.2, -0.5], [0.3, -0.5], [0.4, 0.5]], np.float32)
    # each leg its part's output with the element's sign; the waist the mean of F_e times its four copies
    np.testing.assert_allclose(np.asarray(merge_parts(parts, ops)), [0.1, 0.2, -0.3, -0.4, 0.5], rtol=1e-6)


def test_assembling_from_the_transformed_states_is_equivariant(k4):
    """a(s) = merge of π̂'s output on M_s(g_e) s over e; a(M_s(g_c) s) = M_a(g_c) a(s) for every c."""
    ops = load_spec(k4).operators()
    rng = np.random.default_rng(0)
    w = rng.normal(size=(16, 2)).astype(np.float32)
    s = rng.normal(size=(7, 16)).astype(np.float32)

    def act(x):
        return merge_parts(np.stack([np.tanh(np.asarray(transform_obs(x, ops, e)) @ w) for e in range(4)], -2), ops)

    for c in range(4):
        np.testing.assert_allclose(act(transform_obs(s, ops, c)), transform_act(act(s), ops, c), atol=1e-6)


def test_one_mirror_kept_is_the_spec_without_generators(k4, tmp_path):
    spec = load_spec(k4)
    lr = spec.subgroup(["left-right"])
    alone = tmp_path / "alone.toml"
    alone.write_text(K4.split("[[generators]]")[0].replace('group_order = 4\n', ''))
    ref = load_spec(alone)
    a, b = lr.operators(), ref.operators()
    for f in ("act_perm", "act_sign", "left", "right", "half_sign", "merge_weight", "part_index", "part_sign"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    # the observation as the env emits it keeps the group's four one-hot entries: left-right swaps 0-1 and 2-3
    assert lr.obs_dim == 16 and ref.obs_dim == 14 and lr.group_size == 2
    np.testing.assert_array_equal(a.obs_perm[:12], b.obs_perm[:12])
    np.testing.assert_array_equal(a.obs_sign[:12], b.obs_sign[:12])
    np.testing.assert_array_equal(a.obs_perm[12:], [13, 12, 15, 14])
    assert len({spec_hash(lr), spec_hash(ref), spec_hash(spec)}) == 3
    fh = spec.subgroup(["front-hind"]).operators()  # the other mirror alone: front legs are the base half
    np.testing.assert_array_equal(fh.act_perm, ACT[2][0])
    np.testing.assert_array_equal(fh.left, [0, 1, 4])
    np.testing.assert_array_equal(fh.obs_perm, OBS[2][0])  # its one-hot bit as in the whole group
    with pytest.raises(SpecError, match="no generator 'up-down'; the spec's: left-right, front-hind"):
        spec.subgroup(["up-down"])


BAD = [
    ('{ name = "hr", side = "R", flip = -1, to = "fr" },\n', "",
     "generators[0].joints: no row for joint 'hr'"),
    ('{ name = "hr", side = "R", flip = -1, to = "fr" }', '{ name = "hr", side = "R", flip = -1, to = "hl" }',
     "generators[0].joints[3].to: 'hl' is already the target of generators[0].joints[0]"),
    ('{ name = "hr", side = "R", flip = -1', '{ name = "hr", side = "R", flip = 2',
     "generators[0].joints[3].flip: must be 1 or -1, got 2"),
    ('{ name = "hr", side = "R"', '{ name = "hx", side = "R"', "generators[0].joints[3].name: unknown joint 'hx'"),
    ('{ name = "v", flip = [0] },\n', "", "generators[0].obs: no row for block 'v'"),
    ('{ name = "v", flip = [0] }', '{ name = "q", flip = [0] }', "generators[0].obs[1].name: 'q' is joint-indexed"),
    ('{ name = "v", flip = [0] }', '{ name = "v", flip = [3] }',
     "generators[0].obs[1].flip: index 3 out of range for dim 3"),
    ('{ name = "v", flip = [0] }', '{ name = "v", flip = [0], to = "target_l" }',
     "generators[0].obs[1].to: block 'target_l' has dim 2, 'v' has dim 3"),
    ('name = "front-hind"', 'name = "left-right"',
     "generators[0].name: duplicate generator name 'left-right' (also task.generator)"),
    ('name = "front-hind"', 'name = "front-hind"\nsides = 2', "generators[0].sides: unknown field"),
    ('mode = "symmetric"', 'mode = "asymmetric"', 'generators: mode = "asymmetric" (eq. 9) allows one generator'),
]


@pytest.mark.parametrize("old,new,message", BAD, ids=[b[2].split(":")[0] + f"-{i}" for i, b in enumerate(BAD)])
def test_a_bad_generator_is_one_line_naming_its_field(tmp_path, old, new, message):
    assert old in K4
    p = tmp_path / "bad.toml"
    p.write_text(K4.replace(old, new, 1))
    with pytest.raises(SpecError) as e:
        load_spec(p)
    assert str(e.value).startswith(f"{p}: {message}") and "\n" not in str(e.value)
    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    with pytest.raises(_verify.VerifyError) as r:  # the Rust reader: the same file refused at the same field
        _verify.dense_operators(str(p))
    field = message.split(":")[0]
    assert f": {field}:" in str(r.value) and "\n" not in str(r.value), str(r.value)


def test_both_readers_build_the_k4_toy_alike_and_the_static_audit_passes(k4):
    from symrl.audit import static_audit

    _verify = pytest.importorskip("symrl._verify", reason="native module not built")
    py, rs = load_spec(k4).operators().dense(), _verify.dense_operators(str(k4))
    assert list(rs["generators"]) == ["left-right", "front-hind"]
    for key in ("M_s", "M_a", "M_split", "M_split_inv", "Mhat_a", "G_M_s", "G_M_a", "parts", "part_sign",
                "merge_weight"):
        np.testing.assert_array_equal(py[key], np.asarray(rs[key]), err_msg=key)
    report = static_audit(k4)
    assert report.passed, report.render()
    names = {c.name for c in report.checks}
    assert {"generators_commute", "group_order", "parts_cover", "obs_involution[front-hind]"} <= names


@pytest.mark.parametrize("old,new,failing", [
    # a wrong sign in the second generator: fl -> hl keeps its sign while hl -> fl flips (M_a(g_2)^2 != I)
    ('{ name = "fl", side = "L", flip = -1, to = "hl" }', '{ name = "fl", side = "L", flip = 1, to = "hl" }',
     "act_involution[front-hind]"),
    ("group_order = 4", "group_order = 8", "group_order"),
])
def test_a_planted_error_in_the_group_fails_its_check_by_name(tmp_path, old, new, failing):
    from symrl.audit import static_audit

    p = tmp_path / "planted.toml"
    p.write_text(K4.replace(old, new, 1))
    report = static_audit(p)
    failed = [c.name for c in report.checks if not c.passed]
    assert failing in failed, report.render()

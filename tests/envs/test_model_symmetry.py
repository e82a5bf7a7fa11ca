"""The model check (`symrl.audit.model`) and `symrl.envs.symmetrize` on a tiny two-legged MJCF with
planted asymmetries, against references computed here from the MJCF's own numbers (MuJoCo CPU
model only, no MJX)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from symrl.audit.model import FLOORS, RTOL, audit_rows, check_model
from symrl.envs.symmetrize import symmetrize

S = np.diag([1.0, -1.0, 1.0])
# (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of the left leg; its mirror image has Ixy and Iyz negated
LEFT_INERTIA = np.array([0.03, 0.03, 0.02, 0.002, -0.001, 0.0015])
MIRROR_PRODUCTS = np.array([1, 1, 1, -1, 1, -1])


def _leg(side: str, y: float, mass: float, inertia, damping: float) -> str:
    i = " ".join(f"{v:.17g}" for v in inertia)
    abd = "-0.3 0.5" if y > 0 else "-0.5 0.3"  # an x hinge (F = -1): its range mirrors to -reversed
    return f"""
      <body name="{side}_leg" pos="0 {y} 0">
        <inertial pos="0.01 {0.2 * y} -0.1" mass="{mass:.17g}" fullinertia="{i}"/>
        <joint name="{side}_hip" type="hinge" axis="0 1 0" range="-1 0.5" damping="{damping:.17g}"/>
        <joint name="{side}_abd" type="hinge" axis="1 0 0" range="{abd}" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" friction="0.9 0.01 0.001"/>
      </body>"""


def _model(left_mass=1.0, right_mass=1.0, right_scale=1.0, left_damping=0.1, right_damping=0.1):
    right = LEFT_INERTIA * MIRROR_PRODUCTS * right_scale
    xml = f"""<mujoco><worldbody>
      <body name="torso" pos="0 0 1"><freejoint/>
        <geom type="box" size="0.1 0.15 0.05" mass="5"/>
        {_leg("l", 0.1, left_mass, LEFT_INERTIA, left_damping)}
        {_leg("r", -0.1, right_mass, right, right_damping)}
      </body></worldbody>
      <actuator>
        <motor name="l_hip" joint="l_hip" ctrlrange="-1 1" gear="10"/>
        <motor name="r_hip" joint="r_hip" ctrlrange="-1 1" gear="10"/>
        <motor name="l_abd" joint="l_abd" ctrlrange="-1 1" gear="10"/>
        <motor name="r_abd" joint="r_abd" ctrlrange="-1 1" gear="10"/>
      </actuator></mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _tensor(f):
    xx, yy, zz, xy, xz, yz = f
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _arrays(m):
    out = {}
    for f in dir(m):
        if f.startswith("_"):
            continue
        try:
            x = getattr(m, f)
        except Exception:
            continue
        if isinstance(x, np.ndarray):
            out[f] = x.copy()
    return out


def test_symmetric_model_passes_and_symmetrize_leaves_it_unchanged():
    m = _model()
    rows = check_model(m)
    assert rows and all(r.passed for r in rows), [r for r in rows if not r.passed]
    assert {r.quantity for r in rows} == set(FLOORS) - {"actuator_forcerange"}  # the motors have no force limit
    before = _arrays(m)
    after = _arrays(symmetrize(m))
    changed = [f for f in before if not np.array_equal(before[f], after[f], equal_nan=True)]
    assert changed == []


def test_planted_asymmetries_are_the_failing_rows_with_hand_computed_differences():
    m = _model(left_mass=1.05, right_scale=1.02, left_damping=0.12)
    rows = check_model(m)
    failing = {(r.quantity, r.name, r.partner): r.rel for r in rows if not r.passed}
    # the reference: the MJCF's numbers, mirrored by hand (the legs' frames are the world's at qpos0)
    left, right = _tensor(LEFT_INERTIA), _tensor(LEFT_INERTIA * MIRROR_PRODUCTS * 1.02)
    mirrored = S @ right @ S
    inertia = np.linalg.norm(left - mirrored, 2) / max(np.linalg.norm(left, 2), np.linalg.norm(mirrored, 2))
    want = {("body_mass", "l_leg", "r_leg"): 0.05 / 1.05,
            ("body_inertia", "l_leg", "r_leg"): inertia,
            ("dof_damping", "l_hip", "r_hip"): 0.02 / 0.12}
    assert set(failing) == set(want)
    for k, v in want.items():
        assert failing[k] == pytest.approx(v, rel=1e-9), k
    assert want[("body_inertia", "l_leg", "r_leg")] == pytest.approx(0.02 / 1.02, rel=1e-12)
    # the x hinges' ranges (-0.3, 0.5) and (-0.5, 0.3) are mirror images under F = -1
    abd = [r for r in rows if r.quantity == "jnt_range" and r.name == "l_abd"]
    assert abd and abd[0].rel == 0.0
    summary = {c.name: c for c in audit_rows(rows)}
    assert not summary["model_body_mass"].passed and summary["model_body_mass"].tolerance == RTOL
    assert "l_leg/r_leg" in summary["model_body_mass"].detail
    assert summary["model_geom_size"].passed


def test_symmetrize_averages_in_the_mirrored_frame_and_every_row_passes():
    m = symmetrize(_model(left_mass=1.05, right_scale=1.02, left_damping=0.12, right_mass=1.0))
    assert all(r.passed for r in check_model(m))
    assert all(r.rel < 1e-12 for r in check_model(m))
    assert m.body("l_leg").mass[0] == m.body("r_leg").mass[0] == pytest.approx(1.025)
    assert m.dof_damping[m.joint("l_hip").dofadr[0]] == pytest.approx(0.11)
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    left = data.ximat[m.body("l_leg").id].reshape(3, 3)
    got = left @ np.diag(m.body("l_leg").inertia) @ left.T
    want = (_tensor(LEFT_INERTIA) + _tensor(LEFT_INERTIA * 1.02)) / 2  # the right one mirrored back
    np.testing.assert_allclose(got, want, atol=1e-14)
    np.testing.assert_allclose(m.body_subtreemass[1], 5 + 2 * 1.025)  # derived constants recomputed


def test_anymal_hips_fail_and_pass_after_symmetrize():
    """MuJoCo Menagerie's ANYmal C (root yawed by a half-turn): its hips' inertia tensors differ."""
    from mujoco_menagerie import MenagerieError

    from symrl.audit.model import anymal_model

    try:
        m = anymal_model()
    except (MenagerieError, FileNotFoundError, ValueError) as e:
        pytest.skip(f"no ANYmal C model: {e}")
    bad = {(r.quantity, r.name): r.rel for r in check_model(m) if not r.passed}
    assert bad[("body_inertia", "LF_HIP")] == pytest.approx(0.0372, abs=2e-4)
    assert bad[("body_inertia", "LF_THIGH")] == pytest.approx(0.0075, abs=5e-4)
    assert all(r.passed for r in check_model(symmetrize(m)))

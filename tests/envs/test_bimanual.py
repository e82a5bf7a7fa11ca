"""Bimanual MJX tasks: smoke, physical mirror vs the spec's M_s / M_a, the spec's joint table
against the model's kinematics, objects resting on the table.

XLA compile time dominates on CPU, so each task compiles ONE function (as tests/envs/test_mjx_envs.py
does): a vmapped reset of B envs, then a T-step `lax.scan` that at every step mirrors the current
states x and steps (x, g·x) with (a, M_a a) in one vmapped call. Half of the batch takes uniform
random actions, the other half zero actions (a = 0 holds the home pose: the resting test). Every
assertion reads that one rollout.

Tolerances (float32):
* obs(g·x) == swap_onehot(M_s(obs(x))): OBS_TOL (both sides are the same float32 numbers through
  gathers and sign flips, up to the rotation of the angular velocity; seen: 0). The mirrored
  state is a physical state, so its one-hot is (1, 0); M_s swaps it, hence `swap_onehot`.
* One step on from x and g·x: the lift's reward within STEP_TOL absolute + relative (seen: ~2e-5).
  Two runs of the contact solver (2-3 Newton iterations, not converged) on mirror-image problems
  agree to rounding, amplified by contact stiffness: in the next observation a few entries
  (velocities of a finger or object at the instant of a contact; box contact manifolds also pick
  their points in a frame-dependent order) differ by up to ~1e-2 relative, so that check bounds
  the fraction of entries beyond STEP_TOL (< 0.1%) and the largest error (< 0.1).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from xla_options import XLA_DEFAULTS

from symrl.envs import bimanual
from symrl.envs.mirror import derive_actuator_table, joint_table_disagreements
from symrl.symmetry import load_spec, mirror_act, mirror_obs, swap_onehot

TASKS = bimanual.TASKS
B = 4
"""Envs per task: [0, B/2) random actions, [B/2, B) zero actions."""
T = 100
OBS_TOL = 1e-5
STEP_TOL = 1e-3
COMPILE_OPTIONS = {**XLA_DEFAULTS, "xla_cpu_use_fusion_emitters": False}
"""The rollout audit's XLA options (`symrl.audit.rollout.MJX_COMPILER_OPTIONS`, no CPU fusion emitters), XLA's
defaults otherwise: unoptimised, a mirrored bimanual-place rollout leaves STEP_TOL within 100 steps. Measured on
the 2-core CPU with an empty compilation cache, test_smoke (before: optimisation level 0 for lift and handover,
XLA's defaults for place, whose eight capsule-box pairs ran 16x slower unoptimised / these options): lift 22 / 21 s,
handover 23 / 19 s, place 31 / 20 s."""


def _free_z(mj):
    """qpos index of the height of each free body."""
    return np.array([mj.jnt_qposadr[j] + 2 for j in range(mj.njnt) if mj.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE])


@functools.lru_cache(maxsize=None)
def rollout(task: str) -> dict:
    """The shared rollout of a task, as numpy: [T, B, ...] per key."""
    env = bimanual.make(task)
    ops = env.ops
    z_idx = _free_z(env.mj_model)

    def run(keys, acts):
        # lax.map, not vmap: MJX under vmap traces and compiles markedly slower on CPU.
        state = jax.lax.map(env.reset, keys)

        def one(s, a):
            m = jax.lax.map(env.mirror_state, s)
            pair = jax.tree.map(lambda x, y: jnp.concatenate([x, y]), s, m)
            nb = jax.lax.map(lambda xa: env.step(*xa), (pair, jnp.concatenate([a, mirror_act(a, ops)])))
            ns = jax.tree.map(lambda x: x[:B], nb)
            out = {"obs": s.obs, "mirror_obs": m.obs, "next_obs": ns.obs, "next_mirror_obs": nb.obs[B:],
                   "reward": ns.reward, "mirror_reward": nb.reward[B:], "done": ns.done,
                   "z": ns.pipeline_state.qpos[:, z_idx]}
            return ns, out

        return jax.lax.scan(one, state, acts)[1]

    keys = jax.random.split(jax.random.PRNGKey(0), B)
    acts = jax.random.uniform(jax.random.PRNGKey(1), (T, B, env.action_size), minval=-1.0, maxval=1.0)
    acts = acts.at[:, B // 2:].set(0.0)
    out = jax.tree.map(np.asarray, jax.jit(run, compiler_options=COMPILE_OPTIONS)(keys, acts))
    out["z0"] = env.mj_model.qpos0[z_idx]
    out["env"] = env
    out["M_s"] = lambda x: np.asarray(swap_onehot(mirror_obs(jnp.asarray(x), ops), ops))
    return out


def _assert_step_equivariant(r):
    """step(g·x, M_a a) = g·step(x, a), observed: all but a few entries within STEP_TOL (abs + rel);
    the few are velocities right at a contact event, where float32 rounding differences between
    the two solves are amplified (see the module docstring)."""
    err = np.abs(r["next_mirror_obs"] - r["M_s"](r["next_obs"])) / (1.0 + np.abs(r["next_obs"]))
    assert (err > STEP_TOL).mean() < 1e-3 and err.max() < 0.1, (err.max(), (err > STEP_TOL).mean())


def _blocks(spec, kind):
    return np.concatenate([np.arange(spec.block_slice(b.name).start, spec.block_slice(b.name).stop)
                           for b in spec.obs if b.kind == kind])


@pytest.mark.parametrize("task", TASKS)
def test_smoke(task):
    r = rollout(task)
    env, spec = r["env"], load_spec(task)
    assert env.observation_size == spec.obs_dim == r["obs"].shape[-1]
    assert env.action_size == spec.act_dim == 12
    assert env.episode_length == spec.env["episode_length"]
    for k in ("obs", "next_obs", "next_mirror_obs", "reward", "mirror_reward"):
        assert np.isfinite(r[k]).all(), k
    assert not r["done"].any()
    np.testing.assert_array_equal(r["obs"][..., -2:], np.broadcast_to([1.0, 0.0], r["obs"].shape[:-1] + (2,)))


@pytest.mark.parametrize("task", TASKS)
def test_spec_joint_table_is_derived_from_kinematics(task):
    spec = load_spec(task)
    mj = bimanual.make_model(task)
    assert joint_table_disagreements(spec, mj) == []
    derived = derive_actuator_table(mj)
    assert [(j.name, j.side, j.flip, spec.joints[j.to].name) for j in spec.joints] == \
        [(n, derived[n].side, derived[n].flip, derived[n].partner) for n in (j.name for j in spec.joints)]


def test_unmirrored_model_is_rejected():
    xml = bimanual.model_xml("bimanual-lift").replace('range="-0.8 0.8"', 'range="-0.7 0.8"', 1)
    with pytest.raises(ValueError, match="does not mirror"):
        derive_actuator_table(mujoco.MjModel.from_xml_string(xml))


@pytest.mark.parametrize("task", TASKS)
def test_objects_rest_on_table(task):
    """Zero actions for 100 steps: every free body stays on the table (no fall-through, no drift)."""
    r = rollout(task)
    z = r["z"][:, B // 2:]  # [T, B/2, n_objects]
    assert np.abs(z - r["z0"]).max() < 3e-3, (z.min(axis=(0, 1)), z.max(axis=(0, 1)), r["z0"])
    assert (r["z"] > -0.01).all()


def test_lift_mirror_is_a_symmetry():
    """bimanual-lift (eq. 8): obs(mirror_state(x)) = M_s(obs(x)) and the reward is invariant."""
    r = rollout("bimanual-lift")
    np.testing.assert_allclose(r["mirror_obs"], r["M_s"](r["obs"]), atol=OBS_TOL)
    np.testing.assert_allclose(r["mirror_reward"], r["reward"], atol=STEP_TOL, rtol=STEP_TOL)
    _assert_step_equivariant(r)
    assert np.abs(r["mirror_obs"] - r["obs"]).max() > 0.1  # the states are not trivially symmetric


ONE_SIDED = {
    # task: (block, sign of its y at reset): the initial distribution is one-sided
    "bimanual-handover": [("object_pos", +1), ("goal_pos", -1)],
    "bimanual-place": [("block_pos", -1), ("cup_pos", +1)],
}


@pytest.mark.parametrize("task", sorted(ONE_SIDED))
def test_asymmetric_operator(task):
    """Eq. 9: M_s permutes + flips the intrinsic part like the physical mirror and only flips the
    extrinsic part (object identities stay). The mirrored state is physically valid, but the task
    is one-sided: mirrored initial states lie outside the initial distribution."""
    r = rollout(task)
    spec = load_spec(task)
    ops = spec.operators()
    intr, extr = _blocks(spec, "intrinsic"), _blocks(spec, "extrinsic")
    ms = r["M_s"](r["obs"])
    np.testing.assert_allclose(r["mirror_obs"][..., intr], ms[..., intr], atol=OBS_TOL)
    np.testing.assert_array_equal(ops.obs_perm[extr], extr)  # no permutation of objects
    np.testing.assert_array_equal(ms[..., extr], r["obs"][..., extr] * ops.obs_sign[extr])
    # flipping each object's pose is its physical mirror too (each object maps to itself)
    np.testing.assert_allclose(r["mirror_obs"][..., extr], ms[..., extr], atol=OBS_TOL)
    _assert_step_equivariant(r)
    for block, sign in ONE_SIDED[task]:
        y = spec.block_slice(block).start + 1
        assert (sign * r["obs"][0, :, y] > 0.02).all(), block
        assert (sign * r["mirror_obs"][0, :, y] < -0.02).all(), block


# --- feasibility: a scripted policy (resolved-rate IK in plain MuJoCo, no compile) ---------------

class _Scripted:
    """Moves one grip point at a time to a target with the hand kept vertical (damped least
    squares on the grip point and the hand's z axis), then holds the servo targets for a while."""

    def __init__(self, task, objects):
        env = bimanual.make(task)
        self.mj = mj = env.mj_model
        self.d = mujoco.MjData(mj)
        self.d.qpos[:] = env._qpos0
        for name, pos in objects.items():
            self.d.qpos[mj.joint(name).qposadr[0]:mj.joint(name).qposadr[0] + 3] = pos
        mujoco.mj_forward(mj, self.d)
        jid = [mj.actuator_trnid[a, 0] for a in env._aid]
        self.aid, self.qadr, self.vadr = env._aid, mj.jnt_qposadr[jid], mj.jnt_dofadr[jid]
        self.lo, self.hi = mj.jnt_range[jid].T
        self.hands = [mj.body(f"{s}_hand").id for s in ("left", "right")]
        self.q = self.d.qpos[self.qadr].copy()
        self.fingers = [env.spec.joint_index(f"{s}_finger_a") for s in ("left", "right")]

    def grip(self, d, k):
        return d.xpos[self.hands[k]] + d.xmat[self.hands[k]].reshape(3, 3) @ np.array(bimanual.GRIP)

    def move(self, k, target, close=None, steps=50):
        mj, dd = self.mj, mujoco.MjData(self.mj)
        dd.qpos[:] = self.d.qpos
        cols = self.vadr[6 * k:6 * k + 5]
        for _ in range(200):
            dd.qpos[self.qadr] = self.q
            mujoco.mj_kinematics(mj, dd)
            mujoco.mj_comPos(mj, dd)
            jp, jr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
            mujoco.mj_jac(mj, dd, jp, jr, self.grip(dd, k), self.hands[k])
            z = dd.xmat[self.hands[k]].reshape(3, 3)[:, 2]
            e = np.concatenate([np.asarray(target) - self.grip(dd, k), 0.3 * np.cross(z, [0.0, 0.0, 1.0])[:2]])
            jac = np.vstack([jp[:, cols], 0.3 * jr[:2, cols]])
            self.q[6 * k:6 * k + 5] += 0.5 * np.linalg.lstsq(jac, e, rcond=None)[0]
            self.q = np.clip(self.q, self.lo, self.hi)
        if close is not None:
            self.q[self.fingers[k]] = self.hi[self.fingers[k]] if close else 0.1
        self.d.ctrl[self.aid] = self.q
        for _ in range(steps * 4):
            mujoco.mj_step(mj, self.d)

    def pos(self, body):
        return self.d.xpos[self.mj.body(body).id].copy()


def test_lift_is_feasible():
    """Both hands at the grasp points, close, raise 15 cm: the bar comes up level."""
    s = _Scripted("bimanual-lift", {})
    left, right = s.pos("bar") + [0, bimanual.BAR_GRASP_Y, 0], s.pos("bar") - [0, bimanual.BAR_GRASP_Y, 0]
    for dz, close in ((0.07, False), (0.0, False), (0.0, True), (0.15, True)):
        s.move(0, left + [0, 0, dz], close, steps=1)
        s.move(1, right + [0, 0, dz], close)
    bar = s.mj.joint("bar").qposadr[0]
    assert s.d.qpos[bar + 2] > 0.12, s.d.qpos[bar:bar + 3]
    assert abs(s.d.qpos[bar + 1]) < 0.02


def test_place_is_feasible():
    """The right hand picks the block and drops it into the cup: the reward's `inside` holds."""
    block, cup = np.array([bimanual.TABLE_X, -0.16, 0.02]), np.array([bimanual.TABLE_X, 0.06, 0.0])
    s = _Scripted("bimanual-place", {"block": block, "cup": cup})
    for target, close in ((block + [0, 0, 0.07], False), (block, False), (block, True), (block + [0, 0, 0.1], True),
                          (cup + [0, 0, 0.12], True), (cup + [0, 0, 0.06], True), (cup + [0, 0, 0.06], False)):
        s.move(1, target, close)
    b, c = s.pos("block"), s.pos("cup")
    assert np.linalg.norm(b[:2] - c[:2]) < 0.03 and 0.0 < b[2] - c[2] < 2 * bimanual.CUP_RIM, (b, c)

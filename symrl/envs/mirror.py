"""Physical mirroring of MuJoCo models and MJX states across a coordinate plane: by default the
sagittal plane (y -> -y, left <-> right); with ``axis = 0`` the frontal plane (x -> -x, front <->
hind, a quadruped's second mirror). Every function below takes the reflected axis as ``axis``
(default 1); the description uses the default's S = diag(1, -1, 1), the other axes read alike with
S = diag(±1) flipping that axis (`reflection`).

With the reflection S = diag(1, -1, 1):
- polar vectors (positions, linear velocities, forces) map to S v: y flips;
- pseudovectors (angular velocities, torques, hinge axes) map to -S w: x and z flip;
- a rotation R maps to S R S; a unit quaternion (w, x, y, z) to (w, -x, y, -z);
- a hinge joint with world axis u and anchor p maps onto the joint whose anchor is S p and
  whose axis is -S u (same angle, F = +1) or S u (opposite angle, F = -1); a slide joint's axis
  is polar: its partner's axis is S u (F = +1) or -S u (F = -1).

A body's partner sits at the mirrored position with the mirrored frame S R S, or with that frame
turned by a half-turn about one of its own axes (`body_frame_turns`): a left hand built as its own
model (MuJoCo Menagerie's Shadow Hands) mirrors the right hand's geometry while its body frames
keep right-handed axes chosen another way. Free bodies pair with the free body at their mirror
image (a body mapping to itself, or two balls swapping).

Joint tables are **derived from the model's kinematics** in its default pose (``qpos0``), never
typed in: ``derive_hinge_table`` matches every hinge's mirrored anchor and axis against all
hinges; ``derive_actuator_table`` carries that through each actuator's transmission (a joint, or
a fixed tendon whose mirrored coefficient list must match another tendon's). A joint's side is
the sign of its anchor's y in the robot's own frame (`side_frame_y`): its root body's, so that a
root yawed by a half-turn (MuJoCo Menagerie's ANYmal C faces -x) still has its left legs on the
left; under ``axis = 0`` the sign of its x there, so that "L" is the robot's front (its own +x)
and "R" its hind half. The task specs in ``tasks/`` must agree with these tables: `joint_table_disagreements` is
the one comparison, which the env's refusal (`JointTableError`) and the rollout audit's
``spec_vs_kinematics`` row both read (tests/envs/test_mjx_envs.py checks the shipped specs).

``DataMirror`` applies the mirror to an ``mjx.Data``: the state that defines the next step
(qpos, qvel, act, ctrl, warm start) and the derived fields that observations and rewards read
(body poses, actuator forces, sensors). Other derived fields are left as they are; the next
``mjx.step`` recomputes them from the mirrored state.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

import mujoco
import numpy as np

from symrl.symmetry import SpecError

S = np.diag([1.0, -1.0, 1.0])
POLAR = np.array([1.0, -1.0, 1.0])   # sign pattern of a mirrored polar vector
PSEUDO = np.array([-1.0, 1.0, -1.0])  # ... of a mirrored pseudovector
QUAT = np.array([1.0, -1.0, 1.0, -1.0])  # ... of a mirrored unit quaternion (w, x, y, z)


@dataclasses.dataclass(frozen=True)
class Reflection:
    """The reflection across the coordinate plane normal to ``axis`` (0: x -> -x, 1: y -> -y, 2: z -> -z)
    and its sign patterns: ``S`` the matrix, ``polar`` (S's diagonal), ``pseudo`` (-polar) and ``quat``
    (w kept, the vector part as a pseudovector)."""

    axis: int
    S: np.ndarray
    polar: np.ndarray
    pseudo: np.ndarray
    quat: np.ndarray


def reflection(axis: int = 1) -> Reflection:
    """The `Reflection` across the plane normal to ``axis``; axis 1 is the module's S, POLAR, PSEUDO
    and QUAT themselves.

    Raises:
        ValueError: an axis other than 0, 1 or 2.
    """
    if axis == 1:
        return Reflection(1, S, POLAR, PSEUDO, QUAT)
    if axis not in (0, 2):
        raise ValueError(f"mirror axis must be 0 (x), 1 (y) or 2 (z), got {axis!r}")
    polar = np.ones(3)
    polar[axis] = -1.0
    return Reflection(axis, np.diag(polar), polar, -polar, np.concatenate([[1.0], -polar]))


@dataclasses.dataclass(frozen=True)
class MirrorRow:
    """One derived row: ``name`` maps onto ``partner`` with sign ``flip``; ``side`` L, R or L+R."""

    name: str
    partner: str
    flip: int
    side: str


# --- jit-able helpers on raw arrays --------------------------------------------------------------

def mirror_free_qpos(q, axis: int = 1):
    """Free-joint qpos [..., 7] = (x, y, z, qw, qx, qy, qz) -> mirrored."""
    import jax.numpy as jnp

    r = reflection(axis)
    return q * jnp.asarray(np.concatenate([r.polar, r.quat]), q.dtype)


def mirror_free_qvel(v, axis: int = 1):
    """Free-joint qvel [..., 6] = (world linear velocity, body-frame angular velocity) -> mirrored.

    The world linear velocity is polar (y flips). The body-frame angular velocity is a
    pseudovector expressed in a frame that itself mirrors (R -> S R S), so it maps to -S w too.
    """
    import jax.numpy as jnp

    r = reflection(axis)
    return v * jnp.asarray(np.concatenate([r.polar, r.pseudo]), v.dtype)


def side_of(y: float, tol: float) -> str:
    """The side of a point whose coordinate along the mirror's axis in the robot's frame is `y`
    (`side_frame_y`): "L" above `tol` (left; front under ``axis = 0``), "R" below `-tol`, else "L+R"."""
    return "L" if y > tol else ("R" if y < -tol else "L+R")


# --- derivation from the model -------------------------------------------------------------------

def default_kinematics(model: mujoco.MjModel) -> mujoco.MjData:
    """An ``MjData`` at ``qpos0`` with its kinematics (and centre-of-mass frames) computed."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    return data


def side_frame_y(model: mujoco.MjModel, data: mujoco.MjData, points: np.ndarray, bodies: np.ndarray,
                 tol: float = 1e-6, axis: int = 1) -> np.ndarray:
    """[n] y of world `points` [n, 3] (each fixed on one of `bodies` [n]) in the frame their side
    is read in, at the pose of `data`: the frame of the body's root (the world body's child above
    it) where that root is its own mirror image (on the plane y = 0, its frame S R S = R: upright,
    turned by a half-turn about z, as ANYmal C's base, or upside down), so that a yawed robot's
    left is its own left; else the world's (a root off the plane, e.g. one of two arms on
    mirrored bases, whose common frame is the world's). With ``axis = 0`` the same for x and the
    plane x = 0: a point's x in the frame of a root on that plane, so that a robot's front is its
    own +x (ANYmal C's front legs sit at the world's -x in its default pose)."""
    polar = reflection(axis).polar
    root = model.body_rootid[np.asarray(bodies, int)]
    pos, mat = data.xpos[root], data.xmat[root].reshape(-1, 3, 3)
    own = (np.abs(pos[:, axis]) < tol) & np.all(np.abs(mat * np.outer(polar, polar) - mat) < 1e-6, axis=(1, 2))
    local = np.einsum("nji,nj->ni", mat, points - pos)[:, axis]  # R^T (p - p_root)
    return np.where(own, local, points[:, axis])


def _match(points: np.ndarray, target: np.ndarray, tol: float) -> np.ndarray:
    return np.nonzero(np.linalg.norm(points - target, axis=-1) < tol)[0]


def derive_hinge_table(model: mujoco.MjModel, tol: float = 1e-6, axis: int = 1) -> dict[str, MirrorRow]:
    """Partner and sign of every hinge and slide joint, from anchors and axes in the default pose,
    under the reflection across the plane normal to `axis` (`reflection`).

    A joint's side is read from its anchor in the robot's frame (`side_frame_y`).

    Raises ValueError naming the joint if a joint has no mirror image (the model is not
    left-right symmetric about y = 0; for ``axis = 0``, front-hind symmetric about x = 0).
    """
    S = reflection(axis).S
    data = default_kinematics(model)
    kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = [j for j in range(model.njnt) if int(model.jnt_type[j]) in kinds]
    anchors = data.xanchor[joints]
    side_y = side_frame_y(model, data, anchors, model.jnt_bodyid[joints], tol, axis) if joints else []
    axes = data.xaxis[joints] / np.linalg.norm(data.xaxis[joints], axis=1, keepdims=True)
    types = model.jnt_type[joints]
    rows = {}
    for k, j in enumerate(joints):
        name = model.joint(j).name
        pseudo = -1.0 if types[k] == mujoco.mjtJoint.mjJNT_HINGE else 1.0
        m_anchor, m_axis = S @ anchors[k], pseudo * (S @ axes[k])
        found = []
        for c in _match(anchors, m_anchor, tol):
            dot = float(axes[c] @ m_axis)
            if types[c] == types[k] and abs(abs(dot) - 1.0) < tol:
                found.append((c, 1 if dot > 0 else -1))
        if len(found) != 1:
            raise ValueError(f"joint {name!r}: {len(found)} joints of its type at its mirrored anchor "
                             f"{m_anchor.round(4)} with axis ±{m_axis.round(4)} (need exactly one)")
        c, flip = found[0]
        partner = model.joint(joints[c]).name
        rows[name] = MirrorRow(name, partner, flip, "L+R" if partner == name else side_of(side_y[k], tol))
    return rows


def _tendon_terms(model: mujoco.MjModel, t: int) -> dict[int, float]:
    if model.tendon_num[t] == 0 or any(
            model.wrap_type[model.tendon_adr[t] + i] != mujoco.mjtWrap.mjWRAP_JOINT
            for i in range(model.tendon_num[t])):
        raise ValueError(f"tendon {model.tendon(t).name!r}: only fixed tendons are supported")
    adr = model.tendon_adr[t]
    return {int(model.wrap_objid[adr + i]): float(model.wrap_prm[adr + i]) for i in range(model.tendon_num[t])}


def derive_tendon_table(model: mujoco.MjModel, hinge: Mapping[str, MirrorRow] | None = None,
                        tol: float = 1e-9, axis: int = 1) -> dict[str, MirrorRow]:
    """Partner and sign of every fixed tendon: L = sum c_j q_j mirrors to sum c_j F_j q_P(j)
    (`hinge` the hinge table, by default `derive_hinge_table`'s for `axis`)."""
    hinge = hinge or derive_hinge_table(model, axis=axis)
    terms = [_tendon_terms(model, t) for t in range(model.ntendon)]
    rows = {}
    for t in range(model.ntendon):
        name = model.tendon(t).name
        mirrored = {model.joint(hinge[model.joint(j).name].partner).id: c * hinge[model.joint(j).name].flip
                    for j, c in terms[t].items()}
        found = []
        for u in range(model.ntendon):
            if set(terms[u]) != set(mirrored):
                continue
            for flip in (1, -1):
                if all(abs(terms[u][j] - flip * c) < tol for j, c in mirrored.items()):
                    found.append((u, flip))
        if len(found) != 1:
            raise ValueError(f"tendon {name!r}: {len(found)} tendons match its mirror image (need exactly one)")
        u, flip = found[0]
        sides = {hinge[model.joint(j).name].side for j in terms[t]}
        side = sides.pop() if len(sides) == 1 else "L+R"
        rows[name] = MirrorRow(name, model.tendon(u).name, flip, side)
    return rows


def actuator_partners(model: mujoco.MjModel,
                      hinge: Mapping[str, MirrorRow]) -> list[tuple[int | None, MirrorRow | None]]:
    """Per actuator, the actuator that drives the mirror image of its transmission and the mirror row
    of that transmission (a hinge of `hinge` or a fixed tendon); ``(None, None)`` for an actuator
    with another transmission, or a joint `hinge` does not hold.

    Raises:
        ValueError: an actuator whose transmission's mirror image no actuator drives.
    """
    tendon = derive_tendon_table(model, hinge) if model.ntendon else {}
    by_trn = {(int(model.actuator_trntype[u]), int(model.actuator_trnid[u, 0])): u for u in range(model.nu)}
    out = []
    for u in range(model.nu):
        typ, obj = int(model.actuator_trntype[u]), int(model.actuator_trnid[u, 0])
        if typ == mujoco.mjtTrn.mjTRN_JOINT and model.joint(obj).name in hinge:
            r = hinge[model.joint(obj).name]
            key = (typ, model.joint(r.partner).id)
        elif typ == mujoco.mjtTrn.mjTRN_TENDON:
            r = tendon[model.tendon(obj).name]
            key = (typ, model.tendon(r.partner).id)
        else:
            out.append((None, None))
            continue
        if key not in by_trn:
            name = model.actuator(u).name
            raise ValueError(f"actuator {name!r}: no actuator drives its mirror image {r.partner!r}")
        out.append((by_trn[key], r))
    return out


def derive_actuator_table(model: mujoco.MjModel, tol: float = 1e-6, axis: int = 1) -> dict[str, MirrorRow]:
    """Partner and sign of every actuator, through its transmission (hinge joint or fixed tendon),
    under the reflection across the plane normal to `axis` (`derive_hinge_table`).

    Also checks that partners are mirror images as actuators: equal gear, gain, bias and dynamics
    parameters, and control ranges that map onto each other (``-reversed`` for F = -1). A
    control mapped to itself with F = -1 must have a range symmetric about 0.
    """
    rows = {}
    for a, (b, r) in enumerate(actuator_partners(model, derive_hinge_table(model, axis=axis))):
        name = model.actuator(a).name
        if b is None:
            raise ValueError(f"actuator {name!r}: transmission type {model.actuator_trntype[a]} (or a joint without "
                             "a mirror row) not supported")
        for field in ("actuator_gear", "actuator_gainprm", "actuator_biasprm", "actuator_dynprm",
                      "actuator_dyntype", "actuator_gaintype", "actuator_biastype"):
            if not np.allclose(getattr(model, field)[a], getattr(model, field)[b], atol=tol):
                raise ValueError(f"actuator {name!r}: {field} differs from its partner {model.actuator(b).name!r}")
        lo, hi = model.actuator_ctrlrange[a]
        want = model.actuator_ctrlrange[b] if r.flip > 0 else -model.actuator_ctrlrange[b][::-1]
        if model.actuator_ctrllimited[a] and not np.allclose([lo, hi], want, atol=tol):
            raise ValueError(f"actuator {name!r}: ctrlrange {[lo, hi]} does not mirror onto {list(want)}")
        if r.flip < 0 and model.actuator_biasprm[a, 0] != 0:
            raise ValueError(f"actuator {name!r}: a constant bias term does not change sign under F = -1")
        rows[name] = MirrorRow(name, model.actuator(b).name, r.flip, r.side)
    return rows


def _frame_partners(pos: np.ndarray, mat: np.ndarray, names: list[str], what: str, tol: float,
                    only=None, S: np.ndarray = S) -> np.ndarray:
    """Partner index of each frame (position + orientation) under the mirror `S`; [n] int.

    ``only``: indices to match (the others keep themselves), e.g. the sites that carry sensors.
    """
    perm = np.arange(len(pos))
    for i in (range(len(pos)) if only is None else only):
        cand = _match(pos, S @ pos[i], tol)
        target = S @ mat[i].reshape(3, 3) @ S
        cand = [c for c in cand if np.allclose(mat[c].reshape(3, 3), target, atol=1e-5)]
        if len(cand) != 1:
            raise ValueError(f"{what} {names[i]!r}: {len(cand)} {what}s at its mirror image (need exactly one)")
        perm[i] = cand[0]
    return perm


def _half_turn(m: np.ndarray, atol: float = 1e-5) -> bool:
    """Whether a rotation matrix is the identity or a half-turn about one of the frame's axes."""
    return any(np.allclose(m, np.diag(d), atol=atol) for d in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)))


def derive_body_partners(model: mujoco.MjModel, tol: float = 1e-6, axis: int = 1) -> np.ndarray:
    """[nbody] partner body of each body: the body at its mirrored position in the default pose,
    child of its parent's partner, whose frame is the mirrored frame S R S or that turned by a
    half-turn about one of its axes (`body_frame_turns`); among several, the one with the exact
    mirrored frame. Bodies are visited parents first (MuJoCo's body order). S reflects `axis`."""
    S = reflection(axis).S
    data = default_kinematics(model)
    mat = data.xmat.reshape(-1, 3, 3)
    perm = np.arange(model.nbody)
    for b in range(1, model.nbody):
        parent = perm[model.body_parentid[b]]
        target = S @ mat[b] @ S
        cand = [c for c in _match(data.xpos, S @ data.xpos[b], tol) if model.body_parentid[c] == parent]
        exact = [c for c in cand if np.allclose(mat[c], target, atol=1e-5)]
        turned = [c for c in cand if _half_turn(target.T @ mat[c])]
        found = exact if exact else turned
        if len(found) != 1:
            raise ValueError(f"body {model.body(b).name!r}: {len(found)} bodies at its mirror image (need exactly one)")
        perm[b] = found[0]
    return perm


def body_frame_turns(model: mujoco.MjModel, perm: np.ndarray, inertial: bool = False, axis: int = 1) -> np.ndarray:
    """[nbody, 3, 3] T_b with R_b = S R_P(b) S T_b for the body frames (``inertial``: the inertial
    frames) in the default pose, P the partners (`derive_body_partners` of the same `axis`): the
    identity for a mirrored frame, a half-turn for one turned (identity or diagonal ±1 entries).
    Rigid bodies keep the relation in every pose, so the mirrored frame of b is S R_P(b) S T_b."""
    S = reflection(axis).S
    data = default_kinematics(model)
    mat = (data.ximat if inertial else data.xmat).reshape(-1, 3, 3)
    out = np.stack([(S @ mat[perm[b]] @ S).T @ mat[b] for b in range(model.nbody)])
    bad = [model.body(b).name for b in range(model.nbody) if not _half_turn(out[b])]
    if bad and not inertial:
        raise ValueError(f"bodies {bad}: frames are not mirror images up to a half-turn")
    return np.round(out) if not bad else out


_SENSOR_SIGN = {
    int(mujoco.mjtSensor.mjSENS_FORCE): POLAR, int(mujoco.mjtSensor.mjSENS_VELOCIMETER): POLAR,
    int(mujoco.mjtSensor.mjSENS_ACCELEROMETER): POLAR, int(mujoco.mjtSensor.mjSENS_TORQUE): PSEUDO,
    int(mujoco.mjtSensor.mjSENS_GYRO): PSEUDO,
}


# subtree sensors: a world-frame vector of a body's subtree (object type body)
_SUBTREE_SIGN = {
    int(mujoco.mjtSensor.mjSENS_SUBTREECOM): POLAR, int(mujoco.mjtSensor.mjSENS_SUBTREELINVEL): POLAR,
    int(mujoco.mjtSensor.mjSENS_SUBTREEANGMOM): PSEUDO,
}


def _sign_table(table: dict[int, np.ndarray], r: Reflection) -> dict[int, np.ndarray]:
    """A sensor sign table (POLAR / PSEUDO entries) for the reflection `r`."""
    return {t: (r.polar if v is POLAR else r.pseudo) for t, v in table.items()}


def derive_sensor_map(model: mujoco.MjModel, tol: float = 1e-6, axis: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(perm, sign) over ``sensordata``: each site sensor maps to the same-type sensor on the
    mirrored site, in that site's (mirrored) frame (force, torque, gyro, velocimeter,
    accelerometer); each subtree sensor (centre of mass, its velocity, angular momentum; world
    frame) to the same-type sensor of the mirrored body. S reflects `axis`."""
    r = reflection(axis)
    sensor_sign, subtree_sign = _sign_table(_SENSOR_SIGN, r), _sign_table(_SUBTREE_SIGN, r)
    data = default_kinematics(model)
    sensor_sites = sorted({int(model.sensor_objid[s]) for s in range(model.nsensor)
                           if model.sensor_objtype[s] == mujoco.mjtObj.mjOBJ_SITE})
    site_partner = _frame_partners(data.site_xpos, data.site_xmat,
                                   [model.site(i).name for i in range(model.nsite)], "site", tol, sensor_sites, r.S)
    body_partner = derive_body_partners(model, tol, axis) if any(
        int(t) in _SUBTREE_SIGN for t in model.sensor_type) else None
    by_key = {(int(model.sensor_type[s]), int(model.sensor_objid[s])): s for s in range(model.nsensor)}
    perm = np.arange(model.nsensordata)
    sign = np.ones(model.nsensordata)
    for s in range(model.nsensor):
        typ, obj = int(model.sensor_type[s]), int(model.sensor_objid[s])
        if typ in _SUBTREE_SIGN and int(model.sensor_objtype[s]) in (int(mujoco.mjtObj.mjOBJ_BODY),
                                                                     int(mujoco.mjtObj.mjOBJ_XBODY)):
            p = by_key.get((typ, int(body_partner[obj])))
            if p is None:
                raise ValueError(f"sensor {model.sensor(s).name!r}: no sensor of its type on the mirrored body")
            a, b = model.sensor_adr[s], model.sensor_adr[p]
            perm[a:a + 3], sign[a:a + 3] = np.arange(b, b + 3), subtree_sign[typ]
            continue
        if typ not in _SENSOR_SIGN or model.sensor_objtype[s] != mujoco.mjtObj.mjOBJ_SITE:
            raise ValueError(f"sensor {model.sensor(s).name!r}: type {typ} has no mirror rule here")
        p = by_key.get((typ, int(site_partner[obj])))
        if p is None:
            raise ValueError(f"sensor {model.sensor(s).name!r}: no sensor of its type on the mirrored site")
        a, b = model.sensor_adr[s], model.sensor_adr[p]
        perm[a:a + 3] = np.arange(b, b + 3)
        sign[a:a + 3] = sensor_sign[typ]
    return perm, sign


# --- the state mirror ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class DataMirror:
    """Index/sign tables mirroring an ``mjx.Data`` of one model (see module docstring).

    All arrays are numpy constants, closed over by jit.
    """

    qpos_perm: np.ndarray
    qpos_sign: np.ndarray
    dof_perm: np.ndarray
    dof_sign: np.ndarray
    ctrl_perm: np.ndarray
    ctrl_sign: np.ndarray
    act_perm: np.ndarray
    act_sign: np.ndarray
    body_perm: np.ndarray
    sensor_perm: np.ndarray
    sensor_sign: np.ndarray
    body_turn: np.ndarray | None = None
    """[nbody, 3, 3] `body_frame_turns` of the body frames; None when every frame mirrors exactly."""
    inertia_turn: np.ndarray | None = None
    """The same for the inertial frames (``ximat``)."""
    axis: int = 1
    """The reflected axis (`reflection`): 1 across y = 0 (left <-> right), 0 across x = 0 (front <-> hind)."""

    @classmethod
    def build(cls, model: mujoco.MjModel, axis: int = 1) -> "DataMirror":
        """The tables of `model`'s mirror across the plane normal to `axis`, derived from its kinematics."""
        refl = reflection(axis)
        POLAR, PSEUDO, QUAT = refl.polar, refl.pseudo, refl.quat  # noqa: N806 (this axis' sign patterns)
        hinge = derive_hinge_table(model, axis=axis)
        actuator = derive_actuator_table(model, axis=axis) if model.nu else {}
        body_perm = derive_body_partners(model, axis=axis)
        free_of = {int(model.jnt_bodyid[j]): j for j in range(model.njnt)
                   if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE}
        turn, iturn = (body_frame_turns(model, body_perm, axis=axis),
                       body_frame_turns(model, body_perm, inertial=True, axis=axis))
        qpos_perm, qpos_sign = np.arange(model.nq), np.ones(model.nq)
        dof_perm, dof_sign = np.arange(model.nv), np.ones(model.nv)
        for j in range(model.njnt):
            qa, da = model.jnt_qposadr[j], model.jnt_dofadr[j]
            typ = model.jnt_type[j]
            if typ == mujoco.mjtJoint.mjJNT_FREE:
                b = int(model.jnt_bodyid[j])
                if model.body_parentid[b] != 0:
                    raise ValueError("only a free joint on a root body is supported")
                p = free_of.get(int(body_perm[b]))
                if p is None or not np.allclose(turn[b], np.eye(3)):
                    raise ValueError(f"free body {model.body(b).name!r}: its mirror image is not a free body "
                                     f"with the mirrored frame")
                pa, pd = model.jnt_qposadr[p], model.jnt_dofadr[p]
                qpos_perm[qa:qa + 7], dof_perm[da:da + 6] = np.arange(pa, pa + 7), np.arange(pd, pd + 6)
                qpos_sign[qa:qa + 7] = np.concatenate([POLAR, QUAT])
                dof_sign[da:da + 6] = np.concatenate([POLAR, PSEUDO])
            elif typ == mujoco.mjtJoint.mjJNT_HINGE or typ == mujoco.mjtJoint.mjJNT_SLIDE:
                r = hinge[model.joint(j).name]
                p = model.joint(r.partner).id
                if model.qpos0[qa] != 0 or model.qpos0[model.jnt_qposadr[p]] != 0:
                    raise ValueError(f"joint {r.name!r}: mirroring assumes qpos0 = 0 for hinges and slides")
                qpos_perm[qa], qpos_sign[qa] = model.jnt_qposadr[p], r.flip
                dof_perm[da], dof_sign[da] = model.jnt_dofadr[p], r.flip
            else:
                raise ValueError(f"joint {model.joint(j).name!r}: type {typ} not supported")
        ctrl_perm, ctrl_sign = np.arange(model.nu), np.ones(model.nu)
        act_perm, act_sign = np.arange(model.na), np.ones(model.na)
        for a in range(model.nu):
            r = actuator[model.actuator(a).name]
            b = model.actuator(r.partner).id
            ctrl_perm[a], ctrl_sign[a] = b, r.flip
            if model.actuator_actnum[a]:
                n, aa, ba = model.actuator_actnum[a], model.actuator_actadr[a], model.actuator_actadr[b]
                act_perm[aa:aa + n], act_sign[aa:aa + n] = np.arange(ba, ba + n), r.flip
        sensor_perm, sensor_sign = derive_sensor_map(model, axis=axis)
        f32 = lambda x: np.asarray(x, np.float32)  # noqa: E731
        i32 = lambda x: np.asarray(x, np.int32)  # noqa: E731
        eye = np.eye(3)
        turns = [None if np.allclose(t, eye, atol=1e-6) else f32(t) for t in (turn, iturn)]
        return cls(i32(qpos_perm), f32(qpos_sign), i32(dof_perm), f32(dof_sign), i32(ctrl_perm), f32(ctrl_sign),
                   i32(act_perm), f32(act_sign), i32(body_perm), i32(sensor_perm), f32(sensor_sign), *turns, axis)

    def __call__(self, d):
        """Mirror an ``mjx.Data`` (jit-able)."""
        import jax.numpy as jnp

        refl = reflection(self.axis)
        POLAR, PSEUDO = refl.polar, refl.pseudo  # noqa: N806 (this axis' sign patterns)
        polar = jnp.asarray(POLAR, jnp.float32)
        quat = jnp.asarray(refl.quat, jnp.float32)
        dof = lambda x: x[..., self.dof_perm] * self.dof_sign  # noqa: E731

        def body(x, trailing=1):
            return jnp.take(x, self.body_perm, axis=x.ndim - 1 - trailing)

        six = jnp.asarray(np.concatenate([POLAR, PSEUDO]), jnp.float32)
        # S R S = R * outer(s, s) elementwise, s = S's diagonal; rotations are [nbody, 3, 3] in MJX
        smat = np.outer(POLAR, POLAR).astype(np.float32)

        def mat(x, turn):
            m = body(x, 2) * smat
            return m if turn is None else m @ turn

        xquat = body(d.xquat) * quat
        if self.body_turn is not None:  # the quaternion of S R S T: (S R S)'s times T's
            xquat = _quat_mul(xquat, jnp.asarray(_mat_to_quat(self.body_turn)))
        return d.replace(
            qpos=d.qpos[..., self.qpos_perm] * self.qpos_sign,
            qvel=dof(d.qvel), qacc=dof(d.qacc), qacc_warmstart=dof(d.qacc_warmstart),
            qfrc_applied=dof(d.qfrc_applied), qfrc_actuator=dof(d.qfrc_actuator),
            act=d.act[..., self.act_perm] * self.act_sign,
            ctrl=d.ctrl[..., self.ctrl_perm] * self.ctrl_sign,
            actuator_force=d.actuator_force[..., self.ctrl_perm] * self.ctrl_sign,
            # xfrc_applied rows are (world force, world torque) on each body.
            xfrc_applied=body(d.xfrc_applied) * six,
            xpos=body(d.xpos) * polar, xipos=body(d.xipos) * polar, subtree_com=body(d.subtree_com) * polar,
            xquat=xquat, xmat=mat(d.xmat, self.body_turn), ximat=mat(d.ximat, self.inertia_turn),
            # cvel rows are (angular, linear) velocity about the root's subtree centre of mass, world axes
            cvel=body(d.cvel) * jnp.asarray(np.concatenate([PSEUDO, POLAR]), jnp.float32),
            sensordata=d.sensordata[..., self.sensor_perm] * self.sensor_sign,
        )


def _mat_to_quat(m: np.ndarray) -> np.ndarray:
    """[n, 3, 3] rotations -> [n, 4] unit quaternions (w, x, y, z)."""
    out = np.zeros((len(m), 4))
    for i, r in enumerate(m):
        mujoco.mju_mat2Quat(out[i], np.asarray(r, np.float64).reshape(-1))
    return out.astype(np.float32)


def _quat_mul(a, b):
    """Hamilton product of quaternions (w, x, y, z), broadcasting over leading axes."""
    import jax.numpy as jnp

    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


# --- symmetric domain randomisation --------------------------------------------------------------

def partner_classes(perm: np.ndarray, *more: np.ndarray) -> np.ndarray:
    """[n] class index of each element: an element and its mirror partner share one class, so one
    draw per class gives a randomisation that is itself mirror symmetric. With several
    permutations (one per generator of a group), the classes are the orbits of the group they
    generate, each named by its smallest element: one draw per orbit is symmetric under every
    generator."""
    perm = np.asarray(perm)
    if not more:
        return np.minimum(np.arange(len(perm)), perm).astype(np.int32)
    cls = np.arange(len(perm))
    while True:  # propagate the smallest index along every generator's pairs until nothing changes
        nxt = cls.copy()
        for p in (perm, *more):
            nxt = np.minimum(nxt, nxt[np.asarray(p)])
        if np.array_equal(nxt, cls):
            return cls.astype(np.int32)
        cls = nxt


# --- the spec's joint table against the kinematics ----------------------------------------------

COLUMNS = ("to", "flip", "side")
"""The joint table's columns that the kinematics determine (spec.md's ``to``, ``flip``, ``side``)."""


@dataclasses.dataclass(frozen=True)
class TableDisagreement:
    """One row of a spec's joint table that the table derived from the model contradicts, or an
    actuator of the model that no row names (`joint_table_disagreements`)."""

    name: str
    """The spec row's name, or the actuator's."""
    spec: tuple | None
    """The spec row's (to, flip, side), ``to`` by name; None for an actuator no row names."""
    model: MirrorRow | None
    """The derived row; None for a spec row that names no actuator of the model."""

    @property
    def fields(self) -> tuple[str, ...]:
        """The columns (of `COLUMNS`) in which the spec row differs; empty for a missing row."""
        if self.spec is None or self.model is None:
            return ()
        want = (self.model.partner, self.model.flip, self.model.side)
        return tuple(f for f, a, b in zip(COLUMNS, self.spec, want) if a != b)

    def __str__(self) -> str:
        if self.model is None:
            return f"{self.name}: not an actuator of the model"
        if self.spec is None:
            return f"{self.name}: an actuator of the model that no joint row names"
        want = dict(zip(COLUMNS, (self.model.partner, self.model.flip, self.model.side)))
        got = dict(zip(COLUMNS, self.spec))

        def show(row):
            return " ".join(f"{f}={row[f]:+d}" if f == "flip" else f"{f}={row[f]}" for f in self.fields)

        return f"{self.name}: spec {show(got)}, kinematics {show(want)}"


def joint_table_disagreements(spec, model: mujoco.MjModel, derived: Mapping[str, MirrorRow] | None = None,
                              axis: int = 1, joints=None) -> list[TableDisagreement]:
    """Where ``spec``'s joint table and the table derived from ``model`` (`derive_actuator_table`
    for `axis`, or `derived`) disagree: each spec row whose ``to``, ``flip`` or ``side`` differs or
    that names no actuator (spec order), then each actuator that no row names (model order). Each
    spec row names an actuator of the model (for a joint-driven actuator its name is also the
    joint's). `joints`: the rows to compare, by default the joint table's own (``spec.joints``); a
    further generator's rows (``spec.generators[i].joints``, in joint-table order, each ``to`` an
    index into it) are compared with the table of that generator's axis. The one comparison: the
    env refuses a spec with any (`JointTableError`), the rollout audit's ``spec_vs_kinematics`` row
    names them all and ``--fix`` writes the derived rows."""
    derived = derive_actuator_table(model, axis=axis) if derived is None else derived
    joints = spec.joints if joints is None else joints
    out = []
    for j in joints:
        d = derived.get(j.name)
        row = TableDisagreement(j.name, (joints[j.to].name, j.flip, j.side), d)
        if d is None or row.fields:
            out.append(row)
    named = {j.name for j in joints}
    out += [TableDisagreement(n, None, d) for n, d in derived.items() if n not in named]
    return out


def rows_disagree(n: int) -> str:
    """``"1 row disagrees"``, ``"3 rows disagree"``."""
    return f"{n} row disagrees" if n == 1 else f"{n} rows disagree"


class JointTableError(SpecError):
    """A spec whose joint table the model's kinematics contradict (`joint_table_disagreements`):
    the env refuses to build. One line naming the spec file, the first rows and the command that
    writes the derived table; `rows` holds every disagreement, `model` the model. A `SpecError`,
    so every command reports it as bad input (one line, exit 2)."""

    SHOWN = 3
    """Rows named in the message."""

    def __init__(self, spec, model: mujoco.MjModel, rows: list[TableDisagreement], field: str = "joints"):
        """`field`: the spec field the rows are of, ``joints`` (the joint table) or a further
        generator's ``generators.<name>.joints``, whose derived rows the message states instead of
        naming ``--fix``."""
        self.spec, self.model, self.rows, self.field = spec, model, list(rows), field
        shown = "; ".join(str(r) for r in rows[:self.SHOWN])
        more = f"; and {len(rows) - self.SHOWN} more" if len(rows) > self.SHOWN else ""
        hint = (f"`symrl audit {_audit_target(spec)} --fix` writes the derived table" if field == "joints" else
                "each row's kinematics values above are the derived ones")
        super().__init__(spec.path, field, f"{rows_disagree(len(rows))} with the model's kinematics "
                         f"({shown}{more}); {hint}")


def _audit_target(spec) -> str:
    """How `symrl audit` names this spec: its task name where that resolves to its file, else the path."""
    from pathlib import Path

    from symrl.symmetry import resolve_spec_path

    try:
        if Path(resolve_spec_path(spec.name)).resolve() == Path(spec.path).resolve():
            return spec.name
    except (SpecError, OSError):
        pass
    return str(spec.path)

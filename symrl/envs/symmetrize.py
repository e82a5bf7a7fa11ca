"""Mirror-symmetric physical parameters of a MuJoCo model: partner pairs and their averages.

The partners are the kinematic mirror's (`symrl.envs.mirror`): bodies by `derive_body_partners`,
hinges and slides by `derive_hinge_table` (with its flip F), fixed tendons by
`derive_tendon_table`, actuators through their transmission (joint or tendon), geoms through
their bodies (`geom_partners`). Every quantity is compared, or averaged, in a common frame: the
world's at ``qpos0``, where the sagittal reflection S = diag(1, -1, 1) maps one partner onto the
other (`mirrored_values`):

- body mass: a scalar;
- inertia: MuJoCo stores principal moments d (``body_inertia``) and the principal axes
  (``body_iquat``, rotation Q in the body frame), so the tensor in the body frame is Q diag(d) Q^T
  and in the world's W = R (Q diag(d) Q^T) R^T (R the body's ``xmat``); a mirrored tensor is
  S W S;
- centre of mass: the world offset R ``body_ipos`` from the body's origin, a polar vector (S c);
- joint range, ctrlrange, forcerange: an interval; under F = -1 it maps to -reversed;
- actuator bias: ``biasprm[0]`` (a constant force) changes sign under F = -1, the length and
  velocity coefficients do not (length, velocity and force all change sign);
- the rest (damping, armature, frictionloss, gain, geom size and friction) map to themselves.

`symmetrize` writes each pair's mean in that frame back to both partners; this module sits low in
the package (next to the mirror) so that both the envs and the audit (`symrl.audit.model`) use it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from symrl.envs.mirror import S, actuator_partners, default_kinematics, derive_body_partners, derive_hinge_table

EXACT = 1e-12
"""Relative difference below which `symmetrize` leaves a pair's values as they are (rounding of
the frame changes; an already symmetric model comes back bit for bit)."""

_SIZES = {int(mujoco.mjtGeom.mjGEOM_PLANE): 3, int(mujoco.mjtGeom.mjGEOM_SPHERE): 1,
          int(mujoco.mjtGeom.mjGEOM_CAPSULE): 2, int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): 3,
          int(mujoco.mjtGeom.mjGEOM_CYLINDER): 2, int(mujoco.mjtGeom.mjGEOM_BOX): 3}
"""Entries of ``geom_size`` a primitive uses (meshes, height fields: none)."""


@dataclasses.dataclass(frozen=True)
class Pair:
    """A partner pair of one kind of element (``a <= b``; ``a == b`` for an element on the plane)."""

    kind: str
    """"body", "joint", "actuator" or "geom"."""
    a: int
    b: int
    flip: int = 1
    """F of a joint or actuator pair (+1 otherwise)."""


def geom_partners(model: mujoco.MjModel, body_perm: np.ndarray, data: mujoco.MjData | None = None,
                  tol: float = 1e-4) -> dict[int, int]:
    """Partner geom of each geom that has one: among the partner body's geoms of the same type,
    the one nearest the geom's mirrored world position at ``qpos0`` (within `tol` m, so that a
    slightly asymmetric model still pairs), each taken once, in the body's geom order."""
    data = default_kinematics(model) if data is None else data
    out = {}
    for b in range(model.nbody):
        p = int(body_perm[b])
        if p < b:
            continue
        mine = np.nonzero(model.geom_bodyid == b)[0]
        free = list(np.nonzero(model.geom_bodyid == p)[0])
        for g in mine:
            if g in out:
                continue
            cand = [c for c in free if model.geom_type[c] == model.geom_type[g]]
            dist = [np.linalg.norm(data.geom_xpos[c] - S @ data.geom_xpos[g]) for c in cand]
            if not cand or min(dist) > tol:
                continue
            c = int(cand[int(np.argmin(dist))])
            free.remove(c)
            out[int(g)], out[c] = c, int(g)
    return out


def partner_pairs(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> list[Pair]:
    """Every partner pair (each once) of bodies (the world excluded), hinge and slide joints,
    actuators with a joint or fixed-tendon transmission, and geoms (`geom_partners`).

    Raises:
        ValueError: naming the element, where the kinematics have no mirror image (the mirror's).
    """
    data = default_kinematics(model) if data is None else data
    body_perm = derive_body_partners(model)
    pairs = [Pair("body", b, int(body_perm[b])) for b in range(1, model.nbody) if body_perm[b] >= b]
    hinge = derive_hinge_table(model)
    for r in hinge.values():
        a, b = model.joint(r.name).id, model.joint(r.partner).id
        if a <= b:
            pairs.append(Pair("joint", a, b, r.flip))
    for u, (v, r) in enumerate(actuator_partners(model, hinge)):
        if v is None:
            continue
        if u <= v:
            pairs.append(Pair("actuator", u, v, r.flip))
    geoms = geom_partners(model, body_perm, data)
    pairs += [Pair("geom", g, c) for g, c in sorted(geoms.items()) if g <= c]
    return pairs


def _quat_mat(q) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, np.float64))
    return m.reshape(3, 3)


def world_inertia(model: mujoco.MjModel, data: mujoco.MjData, b: int) -> np.ndarray:
    """[3, 3] body `b`'s inertia tensor about its centre of mass, world axes at the pose of `data`:
    R (Q diag(d) Q^T) R^T, Q from ``body_iquat`` (principal axes in the body frame)."""
    q = _quat_mat(model.body_iquat[b])
    body = q @ np.diag(model.body_inertia[b]) @ q.T
    r = data.xmat[b].reshape(3, 3)
    return r @ body @ r.T


def _interval(x: np.ndarray, flip: int) -> np.ndarray:
    return x if flip > 0 else -x[::-1]


def _bias(x: np.ndarray, flip: int) -> np.ndarray:
    return x if flip > 0 else np.concatenate([-x[:1], x[1:]])


def mirrored_values(model: mujoco.MjModel, data: mujoco.MjData, pair: Pair) -> dict[str, tuple]:
    """{quantity: (value of a, mirror image of b's value)} for one pair, in the common frame (see
    the module docstring); a symmetric pair has equal entries. Limits enter only where limited."""
    m, a, b, f = model, pair.a, pair.b, pair.flip
    if pair.kind == "body":
        ca = data.xmat[a].reshape(3, 3) @ m.body_ipos[a]
        cb = data.xmat[b].reshape(3, 3) @ m.body_ipos[b]
        return {"body_mass": (m.body_mass[a:a + 1], m.body_mass[b:b + 1]),
                "body_inertia": (world_inertia(m, data, a), S @ world_inertia(m, data, b) @ S),
                "body_com": (ca, S @ cb)}
    if pair.kind == "joint":
        da, db = m.jnt_dofadr[a], m.jnt_dofadr[b]
        out = {}
        if m.jnt_limited[a] or m.jnt_limited[b]:
            out["jnt_range"] = (m.jnt_range[a], _interval(m.jnt_range[b], f))
        for q in ("dof_damping", "dof_armature", "dof_frictionloss"):
            x = getattr(m, q)
            out[q] = (x[da:da + 1], x[db:db + 1])
        return out
    if pair.kind == "actuator":
        out = {"actuator_gainprm": (m.actuator_gainprm[a], m.actuator_gainprm[b]),
               "actuator_biasprm": (m.actuator_biasprm[a], _bias(m.actuator_biasprm[b], f))}
        if m.actuator_ctrllimited[a] or m.actuator_ctrllimited[b]:
            out["actuator_ctrlrange"] = (m.actuator_ctrlrange[a], _interval(m.actuator_ctrlrange[b], f))
        if m.actuator_forcelimited[a] or m.actuator_forcelimited[b]:
            out["actuator_forcerange"] = (m.actuator_forcerange[a], _interval(m.actuator_forcerange[b], f))
        return out
    n = _SIZES.get(int(m.geom_type[a]), 0)
    out = {"geom_size": (m.geom_size[a, :n], m.geom_size[b, :n])} if n else {}
    out["geom_friction"] = (m.geom_friction[a], m.geom_friction[b])
    return out


def relative_difference(x, y, floor: float) -> float:
    """|x - y| / max(|x|, |y|, floor): the spectral norm for a [3, 3] tensor, the Euclidean norm
    for a 3-vector (a centre of mass, rotation invariant), the largest entry otherwise."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.size == 0:
        return 0.0
    if x.ndim == 2:
        norm = lambda v: float(np.linalg.norm(v, 2))  # noqa: E731
    elif x.shape == (3,):
        norm = lambda v: float(np.linalg.norm(v))  # noqa: E731
    else:
        norm = lambda v: float(np.max(np.abs(v)))  # noqa: E731
    diff = norm(x - y)
    return diff / max(norm(x), norm(y), floor) if diff else 0.0


def _principal(body_tensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(principal moments [3], quaternion of the principal axes) of a symmetric tensor."""
    d, q = np.linalg.eigh((body_tensor + body_tensor.T) / 2)
    d, q = d[::-1], q[:, ::-1]  # descending, as MuJoCo's compiler orders them
    if np.linalg.det(q) < 0:
        q[:, 2] = -q[:, 2]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, q.reshape(-1))
    return d, quat


def symmetrize(model: mujoco.MjModel) -> mujoco.MjModel:
    """Make `model`'s partner pairs (`partner_pairs`) mirror images of each other, in place: each
    pair's mass, inertia tensor (world axes, then diagonalised in each body's frame), centre of
    mass, joint range, damping, armature, frictionloss, actuator gain, bias, ctrlrange,
    forcerange, geom size and friction become the mean of the pair in the mirrored frame
    (`mirrored_values`), written back to both; a pair on the plane (a == b) keeps its mirror
    symmetric part. Pairs already equal to `EXACT` are left untouched, so a symmetric model comes
    back unchanged. The derived constants (subtree masses, ``invweight0``, ``stat``, ...) are then
    recomputed (``mj_setConst``). Returns `model`.

    Raises:
        ValueError: the kinematics have no mirror image (`partner_pairs`).
    """
    data = default_kinematics(model)
    m = model
    for pair in partner_pairs(m, data):
        a, b, f = pair.a, pair.b, pair.flip
        vals = mirrored_values(m, data, pair)
        todo = {q for q, (x, y) in vals.items() if relative_difference(x, y, 0.0) > EXACT}
        if not todo:
            continue
        mean = {q: (np.asarray(vals[q][0]) + np.asarray(vals[q][1])) / 2 for q in todo}
        if pair.kind == "body":
            if "body_mass" in todo:
                m.body_mass[a] = m.body_mass[b] = mean["body_mass"][0]
            if "body_inertia" in todo:
                w = mean["body_inertia"]
                for body, world in ((a, w), (b, S @ w @ S)):
                    r = data.xmat[body].reshape(3, 3)
                    m.body_inertia[body], m.body_iquat[body] = _principal(r.T @ world @ r)
            if "body_com" in todo:
                c = mean["body_com"]
                m.body_ipos[a] = data.xmat[a].reshape(3, 3).T @ c
                m.body_ipos[b] = data.xmat[b].reshape(3, 3).T @ (S @ c)
        elif pair.kind == "joint":
            if "jnt_range" in todo:
                m.jnt_range[a], m.jnt_range[b] = mean["jnt_range"], _interval(mean["jnt_range"], f)
            for q in todo - {"jnt_range"}:
                x = getattr(m, q)
                x[m.jnt_dofadr[a]] = x[m.jnt_dofadr[b]] = mean[q][0]
        elif pair.kind == "actuator":
            for q in todo:
                x = getattr(m, q)
                back = _bias if q == "actuator_biasprm" else (_interval if q != "actuator_gainprm" else None)
                x[a] = mean[q]
                x[b] = mean[q] if back is None else back(mean[q], f)
        else:
            if "geom_size" in todo:
                n = len(mean["geom_size"])
                m.geom_size[a, :n] = m.geom_size[b, :n] = mean["geom_size"]
            if "geom_friction" in todo:
                m.geom_friction[a] = m.geom_friction[b] = mean["geom_friction"]
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m

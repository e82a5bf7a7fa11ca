"""The model check: are a robot's left/right partners mirror images in their physics, not only in
their kinematics?

The kinematic mirror (`symrl.envs.mirror`) pairs bodies, joints and actuators by where they are;
it does not look at masses, inertias or joint friction, and the sampled rollout audit cannot see
differences of a few percent in an inertia (MuJoCo Menagerie's ANYmal C: its hips' inertia
tensors differ by 3.4 %). `check_model` compares every partner pair of a compiled ``MjModel``
(`symrl.envs.symmetrize.partner_pairs`), each quantity in the mirrored frame
(`symrl.envs.symmetrize.mirrored_values`), one `ModelRow` per pair and quantity:

    rel = |x_a - M x_b| / max(|x_a|, |x_b|, floor)    PASS iff rel <= RTOL

(M the mirror; norms as `relative_difference`: spectral for inertia tensors, Euclidean for
centres of mass, largest entry otherwise).

Tolerances. ``RTOL = 1e-3`` for every quantity: MJCF files print partners' values separately,
often to 4-6 significant digits, so two values meant to be equal can differ by up to 5e-4 of
their size from rounding alone (at 4 digits); a physical asymmetry a policy could feel is well
above that (ANYmal C: thighs 0.7 %, hips 3.4 %). The absolute floor `FLOORS` is the size below
which a quantity counts as zero, so that a difference among near-zero values (a COM on the
joint axis, an unused bias term) is measured against a physical scale, not against itself: a
difference below RTOL x floor always passes (1 mg of mass, 1e-9 kg·m² of inertia, 1 µm of
COM offset or geom size, 1e-5 rad of joint limit, 1e-6 of damping, armature, frictionloss, gain or
bias, 1e-6 of a control or force limit, 1e-4 of a friction coefficient).

`audit_rows` folds the rows into one `symrl.audit.CheckRow` per quantity (the worst pair named),
which `symrl audit TASK` (the rollout audit's run) adds to a spec's static checks
(`with_model_check`). Two shipped models are not symmetric today (dm_control's humanoid:
``right_hip_y`` range -110 deg, ``left_hip_y`` -120 deg; Menagerie's Shadow hands: one palm box
0.0112 vs 0.012 m) and their env modules do not symmetrise yet, so while `STRICT` is False a
failing quantity is reported as a warning line (its relative difference, the tolerance, the worst
pair), not as a failing row: the audit's exit status is unchanged. With `STRICT` a failing
quantity fails the audit (exit 1), as a wrong spec does. It checks the model the env simulates
(``env.mj_model``, after the robot module's edits and its
own symmetrisation, if any). ``python -m symrl.audit.model`` prints the per-pair tables
(docs/audits/model-symmetry.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import mujoco
import numpy as np

from symrl.envs.mirror import default_kinematics
from symrl.envs.symmetrize import mirrored_values, partner_pairs, relative_difference, symmetrize

STRICT = False
"""Whether a model asymmetry fails `symrl audit` (see the module docstring); else a warning."""

RTOL = 1e-3
"""Relative tolerance of every quantity (see the module docstring)."""

FLOORS = {
    "body_mass": 1e-3, "body_inertia": 1e-6, "body_com": 1e-3, "jnt_range": 1e-2, "dof_damping": 1e-3,
    "dof_armature": 1e-3, "dof_frictionloss": 1e-3, "actuator_gainprm": 1e-3, "actuator_biasprm": 1e-3,
    "actuator_ctrlrange": 1e-3, "actuator_forcerange": 1e-3, "geom_size": 1e-3, "geom_friction": 1e-1,
}
"""Absolute floor of each quantity's scale, in its SI unit (see the module docstring)."""

QUANTITIES = tuple(FLOORS)

_KIND_NAME = {"body": mujoco.mjtObj.mjOBJ_BODY, "joint": mujoco.mjtObj.mjOBJ_JOINT,
              "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR, "geom": mujoco.mjtObj.mjOBJ_GEOM}


@dataclasses.dataclass(frozen=True)
class ModelRow:
    """One quantity of one partner pair."""

    quantity: str
    name: str
    partner: str
    """The partner's name (``name`` itself for an element on the plane)."""
    rel: float
    """Relative difference (module docstring)."""
    tolerance: float
    floor: float

    @property
    def passed(self) -> bool:
        return self.rel <= self.tolerance


def _name(model: mujoco.MjModel, kind: str, i: int) -> str:
    n = mujoco.mj_id2name(model, _KIND_NAME[kind], i)
    if n:
        return n
    if kind == "geom":
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.geom_bodyid[i])) or "body"
        k = int(np.sum(model.geom_bodyid[:i] == model.geom_bodyid[i]))
        return f"{body}/geom{k}"
    return f"{kind}{i}"


def check_model(model: mujoco.MjModel) -> list[ModelRow]:
    """Every partner pair's quantities against `RTOL` (rows in pair order: bodies, joints,
    actuators, geoms).

    Raises:
        ValueError: the kinematics have no mirror image (`partner_pairs`).
    """
    data = default_kinematics(model)
    rows = []
    for pair in partner_pairs(model, data):
        name, partner = _name(model, pair.kind, pair.a), _name(model, pair.kind, pair.b)
        for q, (x, y) in mirrored_values(model, data, pair).items():
            rows.append(ModelRow(q, name, partner, relative_difference(x, y, FLOORS[q]), RTOL, FLOORS[q]))
    return rows


def audit_rows(rows: list[ModelRow]):
    """One `symrl.audit.CheckRow` per quantity (``model_<quantity>``, source "model"): the worst
    pair's relative difference, and how many pairs fail."""
    from symrl.audit.static import CheckRow

    out = []
    for q in QUANTITIES:
        mine = [r for r in rows if r.quantity == q]
        if not mine:
            continue
        worst = max(mine, key=lambda r: r.rel)
        bad = sum(not r.passed for r in mine)
        detail = f"worst {worst.name}/{worst.partner}" + (f"; {bad} of {len(mine)} pairs fail" if bad else "")
        out.append(CheckRow(f"model_{q}", worst.rel, RTOL, bad == 0, detail, "model"))
    return out


def task_model(name: str) -> mujoco.MjModel:
    """The MuJoCo model the registered MJX task `name` simulates (``env.mj_model``); the model its
    env refuses to bind, for a spec its kinematics contradict.

    Raises:
        UnknownEnvError: not registered, or its model files or package are missing.
        TypeError: not an MJX task (no MuJoCo model).
    """
    from symrl.envs import load
    from symrl.envs.mirror import JointTableError

    try:
        env = load(name)
    except JointTableError as e:
        return e.model
    if getattr(env, "backend", None) != "mjx" or not hasattr(env, "mj_model"):
        raise TypeError(f"{name}: not an MJX task (no MuJoCo model to check)")
    return env.mj_model


def with_model_check(audit):
    """`audit` (a `symrl.audit.StaticAudit`) with `audit_rows` of its task's model appended (a
    failing one as a warning unless `STRICT`); as it is (or with a warning saying why) when the
    spec's task is not a registered MJX task whose model can be built."""
    from symrl.envs import UnknownEnvError, names

    if audit.spec.name not in names():
        return audit
    try:
        rows = audit_rows(check_model(task_model(audit.spec.name)))
    except TypeError:
        return audit
    except (UnknownEnvError, ValueError) as e:
        warn = f"model symmetry not checked: {e}"
        return dataclasses.replace(audit, warnings=audit.warnings + (warn,))
    failing = () if STRICT else tuple(
        f"{c.name}: {c.residual:.3g} > tolerance {c.tolerance:g} ({c.detail}; `python -m symrl.audit.model "
        f"{audit.spec.name}` lists the pairs)" for c in rows if not c.passed)
    kept = tuple(c for c in rows if STRICT or c.passed)
    return dataclasses.replace(audit, checks=audit.checks + kept, warnings=audit.warnings + failing)


def render(rows: list[ModelRow], title: str, only_failing: bool = False) -> str:
    """A markdown table: quantity, pair, relative difference, tolerance, PASS/FAIL (then a line per
    quantity with its worst pair, when `only_failing` leaves passing rows out)."""
    lines = [f"### {title}", ""]
    bad = [r for r in rows if not r.passed]
    lines.append(f"{len(rows) - len(bad)}/{len(rows)} rows pass (tolerance {RTOL:g} relative).")
    lines += ["", "| quantity | pair | rel. difference | tolerance (floor) | |", "|---|---|---|---|---|"]
    for q in QUANTITIES:
        mine = [r for r in rows if r.quantity == q]
        if not mine:
            continue
        shown = [r for r in mine if not r.passed] if only_failing else mine
        if not shown:
            shown = [max(mine, key=lambda r: r.rel)]
        for r in shown:
            lines.append(f"| {q} | {r.name} / {r.partner} | {r.rel:.3g} | {r.tolerance:g} ({r.floor:g}) | "
                         f"{'PASS' if r.passed else 'FAIL'} |")
    return "\n".join(lines)


def anymal_model() -> mujoco.MjModel:
    """MuJoCo Menagerie's ANYmal C, MJX variant (``scene_mjx``), meshes stripped."""
    from symrl.envs import assets

    return assets.menagerie_spec("anybotics_anymal_c", "scene_mjx").compile()


def main(argv=None) -> int:
    """``python -m symrl.audit.model [TASK ...] [--anymal] [--only-failing]``: the per-pair tables
    (markdown) of each task's model, and of ANYmal C before and after `symmetrize`. Exit 1 if a
    row of a task fails."""
    p = argparse.ArgumentParser(prog="python -m symrl.audit.model", description=main.__doc__)
    p.add_argument("tasks", nargs="*")
    p.add_argument("--anymal", action="store_true", help="also MuJoCo Menagerie's ANYmal C, before and after")
    p.add_argument("--only-failing", action="store_true", help="per quantity, only failing rows (or the worst)")
    args = p.parse_args(argv)
    from symrl.envs.registry import UnknownEnvError
    from symrl.errors import UsageError
    from symrl.symmetry import SpecError
    from symrl.user_modules import import_user_modules

    ok = True
    for i, t in enumerate(args.tasks):
        try:
            if i == 0:
                import_user_modules()  # SYMRL_IMPORT: a task of your own, as for every symrl command
            model = task_model(t)
        except (UsageError, SpecError, UnknownEnvError) as e:
            print(f"error: {e.args[0] if isinstance(e, KeyError) else e}", file=sys.stderr)
            return 2
        rows = check_model(model)
        ok &= all(r.passed for r in rows)
        print(render(rows, f"{t}", args.only_failing), end="\n\n")
    if args.anymal:
        m = anymal_model()
        print(render(check_model(m), "anybotics_anymal_c (scene_mjx), as in Menagerie", args.only_failing),
              end="\n\n")
        print(render(check_model(symmetrize(m)), "anybotics_anymal_c after symmetrize", args.only_failing),
              end="\n\n")
    sys.stdout.flush()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

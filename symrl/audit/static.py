"""The static audit: algebraic checks of a spec's operators, run by the Rust verifier.

Two readers see every spec: Rust parses the file itself and checks the operators it builds; the
operators Python built (the ones the trainer will use) are handed to the same checks as arrays, and
the two readers' dense matrices are compared entry by entry.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from symrl.symmetry import Operators, Spec, SpecError, load_spec


@dataclasses.dataclass(frozen=True)
class CheckRow:
    """One check: its residual against the tolerance it used."""

    name: str
    residual: float
    tolerance: float
    passed: bool
    detail: str = ""
    source: str = "rust"
    """Which operators were checked: "rust" (Rust's own reading of the file), "python"
    (the trainer's operators) or "both" (the comparison of the two)."""


@dataclasses.dataclass(frozen=True)
class StaticAudit:
    """The result of `static_audit` for one spec."""

    spec: Spec
    checks: tuple[CheckRow, ...]
    warnings: tuple[str, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_dict(self) -> dict:
        return {
            "spec": self.spec.path, "task": self.spec.name, "mode": self.spec.mode, "passed": self.passed,
            "obs_dim": self.spec.obs_dim, "act_dim": self.spec.act_dim,
            "checks": [dataclasses.asdict(c) for c in self.checks], "warnings": list(self.warnings),
        }

    def render(self) -> str:
        """A plain-text table: check, residual, tolerance, PASS/FAIL, detail."""
        head = (f"{self.spec.name} ({self.spec.path}): {self.spec.mode}, obs {self.spec.obs_dim}, "
                f"act {self.spec.act_dim} -> {'PASS' if self.passed else 'FAIL'}")
        rows = [("check", "residual", "tolerance", "", "detail")]
        for c in self.checks:
            rows.append((f"{c.name} [{c.source}]", f"{c.residual:.3g}", f"{c.tolerance:.3g}",
                         "PASS" if c.passed else "FAIL", c.detail))
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = [head]
        for r in rows:
            lines.append("  " + "  ".join(r[i].ljust(widths[i]) for i in range(4)) + ("  " + r[4] if r[4] else ""))
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _native():
    try:
        from symrl import _verify
    except ImportError as e:  # the package was not installed with its native module
        raise RuntimeError("symrl._verify (the Rust verifier) is not built; install with `pip install -e .`") from e
    return _verify


def _rows(report, source: str) -> list[CheckRow]:
    return [CheckRow(c.name, float(c.residual), float(c.tolerance), bool(c.passed), c.detail, source)
            for c in report.checks]


def check_python_operators(ops: Operators, onehot_bit: int = 1):
    """Run the Rust static checks on operators built in Python; the operator maps one-hot entry b to
    b xor `onehot_bit`."""
    v = _native()
    return v.check_operators(
        np.asarray(ops.obs_perm, np.int64), np.asarray(ops.obs_sign, np.float64),
        np.asarray(ops.act_perm, np.int64), np.asarray(ops.act_sign, np.float64),
        np.asarray(ops.left, np.int64), ops.onehot, onehot_bit=onehot_bit,
    )


def static_audit(task_or_path) -> StaticAudit:
    """Audit one spec statically.

    Raises:
        SpecError: the file cannot be read (by either reader); one line naming file and field.
    """
    spec = load_spec(task_or_path, warn=False)
    v = _native()
    try:
        rust = v.static_audit(spec.path)
        rust_dense = v.dense_operators(spec.path)
    except v.VerifyError as e:
        # Python accepted the file but Rust did not (a SpecError: the two readers disagree) or the
        # verifier failed on it (an internal error, one line): report it as bad input
        raise SpecError(spec.path, "file", f"rejected by the Rust reader: {e}") from None
    ops = spec.operators()
    rows = _rows(rust, "rust")
    if len(spec.generators) == 1:
        rows += _rows(check_python_operators(ops), "python")
    else:  # each generator's operators as the spec of that mirror alone; the group's are compared below
        for i, g in enumerate(spec.generators):
            alone = check_python_operators(spec.subgroup([g.name]).operators(), onehot_bit=1 << spec.onehot_bit(i))
            rows += [dataclasses.replace(r, name=f"{r.name}[{g.name}]") for r in _rows(alone, "python")]
    py_dense = ops.dense()
    for key in ("M_s", "M_a", "M_split", "M_split_inv", "Mhat_a", "G_M_s", "G_M_a", "parts", "part_sign",
                "merge_weight"):
        a, b = py_dense[key], np.asarray(rust_dense[key])
        if a.shape != b.shape:
            rows.append(CheckRow(f"readers_agree_{key}", float("inf"), 0.0, False,
                                 f"shape {a.shape} (python) vs {b.shape} (rust)", "both"))
            continue
        diff = np.abs(a - b)
        worst = np.unravel_index(int(np.argmax(diff)), diff.shape) if diff.size else ()
        res = float(diff.max()) if diff.size else 0.0
        rows.append(CheckRow(f"readers_agree_{key}", res, 0.0, res == 0.0,
                             "" if res == 0.0 else f"first difference at {tuple(int(i) for i in worst)}", "both"))
    warns = tuple(dict.fromkeys(list(spec.warnings) + list(rust.warnings)))
    return StaticAudit(spec, tuple(rows), warns)


def audits_to_json(audits: list[StaticAudit]) -> str:
    return json.dumps([a.to_dict() for a in audits], indent=2)

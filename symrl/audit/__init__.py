"""Audits of a task's symmetry: static checks of the spec's operators (Rust verifier)."""

from symrl.audit.static import CheckRow, StaticAudit, check_python_operators, static_audit

__all__ = ["CheckRow", "StaticAudit", "check_python_operators", "static_audit"]

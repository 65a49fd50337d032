"""A validation report: each check of one table with its figure, limit and verdict.

:class:`ValidationReport` is what :func:`msic_codegen.verify.validate.validate_table`
fills and ``msic-codegen validate --json`` prints; the planner, spill, compile and target
checks add their rows to it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["Check", "ValidationReport"]


@dataclass
class Check:
    """One check: its figure, the limit it is held to and the verdict."""

    name: str
    verdict: str  # pass | fail | warn | info
    value: Any
    limit: Any
    detail: str = ""


@dataclass
class ValidationReport:
    """Every check of one table, its residual rows and the design figures (``--json``)."""

    file: str
    checks: list[Check] = field(default_factory=list)
    residuals: list[dict[str, Any]] = field(default_factory=list)
    design: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """No check failed (warnings pass)."""
        return all(c.verdict != "fail" for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        """The failed checks."""
        return [c for c in self.checks if c.verdict == "fail"]

    def add(self, name: str, ok: bool | None, value: Any, limit: Any, detail: str = "",
            warn: bool = False) -> None:
        """Record a check: ``ok`` None is information; a failure with ``warn`` only warns."""
        verdict = "info" if ok is None else ("pass" if ok else ("warn" if warn else "fail"))
        self.checks.append(Check(name, verdict, value, limit, detail))

    def to_json(self) -> dict[str, Any]:
        """The report as ``msic-codegen validate --json`` prints it."""
        return {"file": self.file, "pass": self.passed,
                "checks": [asdict(c) for c in self.checks], "residual": self.residuals,
                "design": self.design}

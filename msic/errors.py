"""Errors that name the parameter, the value given and what is allowed.

Every user-facing check in the project raises one of these; the CLIs turn
them into a one-line message and exit code 2.
"""

from __future__ import annotations

from typing import Any


class DesignError(ValueError):
    """A bad input: ``parameter`` got ``value``; ``allowed`` says what would do."""

    def __init__(self, parameter: str, value: Any, allowed: str, hint: str = "") -> None:
        self.parameter = parameter
        self.value = value
        self.allowed = allowed
        self.hint = hint
        msg = f"{parameter}={_fmt(value)}: {allowed}"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)


class IllConditionedError(DesignError):
    """The linear system of Eq. 6 is singular or too ill-conditioned at this tau_a."""


class InfeasibleError(DesignError):
    """No command satisfies the limits (e.g. a tau_a that breaks a_max)."""


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def check_positive(name: str, value: float, unit: str = "") -> float:
    """``value`` as a float if it is finite and > 0, else a DesignError naming ``name``."""
    where = f" in {unit}" if unit else ""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise DesignError(name, value, f"a positive number{where}") from None
    if not (x > 0 and x < float("inf")):
        raise DesignError(name, value, f"a positive, finite number{where}")
    return x

"""Errors that name the parameter, the value given and what is allowed.

One hierarchy under :class:`MsicError`; every user-facing check in the project
raises one of its kinds, and the CLIs turn any of them into the one-line
``error: <parameter>=<value>: <allowed>`` and exit code 2:

- :class:`InputError`: an option, argument, file or path that is not usable
  (a number out of range, an unreadable record, an output folder missing);
- :class:`DesignError`: inputs that are valid one by one but admit no
  command (:class:`IllConditionedError`, :class:`InfeasibleError`);
- :class:`TableError`: a drive table (header) that is malformed or fails a check;
- :class:`BusError`: CAN and CANopen: interfaces, node ids, object
  dictionaries, a drive that does not answer as configured.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["BusError", "DesignError", "IllConditionedError", "InfeasibleError", "InputError",
           "MsicError", "TableError", "check_choice", "check_positive"]


class MsicError(ValueError):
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

    def __reduce__(self) -> tuple[Any, ...]:
        # pickled by its fields (a worker process raises it, the CLI reports it)
        return (self.__class__, (self.parameter, self.value, self.allowed, self.hint))


class InputError(MsicError):
    """An option, argument, file or path that cannot be used as given."""


class DesignError(MsicError):
    """Inputs valid one by one that admit no command as asked."""


class TableError(MsicError):
    """A drive table that is malformed or fails a check."""


class BusError(MsicError):
    """CAN / CANopen: an interface, node, object dictionary or drive that does not serve."""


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


def check_choice(name: str, value: Any, allowed: Iterable[str], shown: Any = None) -> Any:
    """``value`` if it is one of ``allowed``, else an InputError naming ``name``.

    Parameters
    ----------
    name : str
        The input's name, for the error.
    value : any
        The value checked.
    allowed : iterable of str
        The choices (a registry's keys), in the order the message lists them.
    shown : any, optional
        What the message shows as the value (default: ``value``).

    Returns
    -------
    any
        ``value``.

    Raises
    ------
    InputError
        ``value`` not among ``allowed``.
    """
    choices = list(allowed)
    if value not in choices:
        raise InputError(name, value if shown is None else shown, "one of " + ", ".join(choices))
    return value


def check_positive(name: str, value: float, unit: str = "") -> float:
    """``value`` as a float if it is finite and > 0, else an InputError naming ``name``.

    Parameters
    ----------
    name : str
        The input's name, for the error.
    value : float
        The value checked.
    unit : str
        Its unit, for the error message (none by default).

    Returns
    -------
    float
    """
    where = f" in {unit}" if unit else ""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, f"a positive number{where}") from None
    if not (x > 0 and x < float("inf")):
        raise InputError(name, value, f"a positive, finite number{where}")
    return x

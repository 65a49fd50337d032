"""What every command line of the project shares: bad input is one line and exit code 2.

``msic``, ``msic-codegen``, ``msic-drive`` and ``msic-hil`` build their click groups and
commands on :class:`Group` and :class:`Command` and wrap their callbacks in
:func:`usage_errors`: any :class:`~msic.errors.MsicError`, and click's own usage errors,
end as ``error: <parameter>=<value>: <what is allowed>`` on stderr with exit code 2.
Below :mod:`msic.cli`, so a command line uses it without importing the ``msic`` commands.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import Any

import click

from msic.errors import MsicError

__all__ = ["Command", "Group", "OneErrorFormat", "usage_errors", "usage_message"]


def usage_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Any MsicError becomes ``error: <parameter>=<value>: <allowed>`` on stderr, exit 2.

    Parameters
    ----------
    fn : callable
        A click command's callback.

    Returns
    -------
    callable
    """

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except MsicError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)

    return wrapper


def _value_of(opts: list[str], args: list[str]) -> str | None:
    """The value given on the command line for an option (``--x v`` or ``--x=v``)."""
    for i, a in enumerate(args):
        for o in opts:
            if a == o and i + 1 < len(args):
                return args[i + 1]
            if a.startswith(o + "="):
                return a[len(o) + 1:]
    return None


def usage_message(exc: click.ClickException, args: list[str]) -> str:
    """click's own errors in the project's format: ``<parameter>=<value>: <what>``.

    Parameters
    ----------
    exc : click.ClickException
    args : list of str
        The command line, to recover the value given.

    Returns
    -------
    str
    """
    if isinstance(exc, click.MissingParameter) and exc.param is not None:
        return f"{exc.param.name}: missing: {exc.format_message()}"
    if isinstance(exc, click.BadParameter) and exc.param is not None:
        opts = list(exc.param.opts)
        name = opts[0].lstrip("-") if opts and opts[0].startswith("-") else exc.param.name
        value = _value_of(opts, args) if opts[0].startswith("-") else None
        return f"{name}={value}: {exc.message}" if value is not None \
            else f"{name}: {exc.message}"
    if isinstance(exc, click.NoSuchOption):
        more = f" (did you mean {', '.join(sorted(exc.possibilities))}?)" \
            if exc.possibilities else ""
        return f"{exc.option_name}: no such option{more}"
    return exc.format_message()


class OneErrorFormat:
    """Mixin for a CLI's entry point: click's usage errors become ``error: ...`` lines with
    exit 2, like every other bad input of the project (no ``Usage: ... Error:`` block)."""

    def main(self, args: Any = None, prog_name: str | None = None,
             complete_var: str | None = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        argv = list(sys.argv[1:] if args is None else args)
        try:
            rv = super().main(argv, prog_name, complete_var,  # type: ignore[misc]
                              standalone_mode=False, **extra)
        except click.ClickException as exc:
            click.echo(f"error: {usage_message(exc, argv)}", err=True)
            sys.exit(2)
        except click.Abort:
            click.echo("error: aborted", err=True)
            sys.exit(1)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


class Group(OneErrorFormat, click.Group):
    pass


class Command(OneErrorFormat, click.Command):
    pass

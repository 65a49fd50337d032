"""What every command line of the project shares: bad input is one line and exit code 2."""

from __future__ import annotations

import sys
from collections.abc import Callable
from functools import wraps
from typing import Any

import click

from msic.errors import DesignError


def usage_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """A DesignError becomes ``error: <parameter>=<value>: <allowed>`` on stderr, exit 2."""

    @wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except DesignError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(2)

    return wrapper

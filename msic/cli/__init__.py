"""The ``msic`` command line: every command and option set."""

from msic.cli.main import main

__all__ = ["main"]

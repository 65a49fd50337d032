"""``python -m msic.codegen``: the same entry point as the ``msic-codegen`` script."""

from msic.codegen.cli import main

__all__: list[str] = []

main()

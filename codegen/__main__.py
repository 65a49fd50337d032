"""``python -m codegen``: the same entry point as the ``msic-codegen`` script."""

from codegen.cli import main

__all__: list[str] = []

main()

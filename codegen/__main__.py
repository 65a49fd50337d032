"""``python -m msic_codegen``: the same entry point as the ``msic-codegen`` script."""

from msic_codegen.cli.main import main

__all__: list[str] = []

main()

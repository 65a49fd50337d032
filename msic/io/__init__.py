"""Files: atomic writes, plots, specification parsing."""

__all__: list[str] = []

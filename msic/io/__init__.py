"""Files: atomic writes, plots, specification parsing."""

"""Studies over commands and plants: comparison, the paper's Table 2, sweeps."""

__all__: list[str] = []

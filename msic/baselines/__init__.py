"""The commands the paper compares with: TORB, shapers, MMZV, TOZV, S-curve."""

__all__: list[str] = []

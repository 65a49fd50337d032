"""The designer: the MSIC (Eq. 6-7), its move, robustness and fastest stage."""

__all__: list[str] = []

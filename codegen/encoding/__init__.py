"""The move in drive counts: int32 step amplitudes, their rounding, the table's CRC-32."""

__all__: list[str] = []

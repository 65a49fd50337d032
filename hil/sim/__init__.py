"""The crane behind the axis: the modal plant stepped per drive period, its configuration,
the residual swing and sloshing."""

__all__: list[str] = []

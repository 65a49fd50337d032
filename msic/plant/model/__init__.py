"""The plant: the crane and its sloshing tank (Table 1, Eq. 1's modes), one specification of
it, its simulation (and an ODE reference), the figures of merit (Eq. 14), the wall and
swing of every mode for a command."""

__all__: list[str] = []

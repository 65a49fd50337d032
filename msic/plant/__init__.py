"""The crane-and-sloshing plant: model, simulation, figures of merit, identification."""

__all__: list[str] = []

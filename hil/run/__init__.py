"""Both ends in one process: the probe's in-process drive, rigs for tests and benches."""

__all__: list[str] = []

"""What a table is: its spec (and the plant it may take modes from), the table itself,
its bounds and limits, the generator's choices (one registry each) and version."""

__all__: list[str] = []

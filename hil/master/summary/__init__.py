"""What a run leaves: the summary (its JSON keys a contract), how it is computed, its plot."""

__all__: list[str] = []

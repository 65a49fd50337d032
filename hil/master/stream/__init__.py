"""The stream itself: the bridge's cycle (RPDO per SYNC), feedback, stops and the stop path,
segments planned while it runs, the resident mode."""

__all__: list[str] = []

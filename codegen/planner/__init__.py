"""The run-time planner's data: integer stages, exact plans and playback, the gain
schedule's tables."""

__all__: list[str] = []

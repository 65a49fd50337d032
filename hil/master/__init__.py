"""The CANopen master: the drive's link and PDO set-up from its EDS, what the drive says of
itself and the verdict on a table, the bridge's cycle, feedback, stops, segments,
resident moves, the summary and its plot."""

__all__: list[str] = []

"""The commands: ``msic-hil`` (stream, calibrate, probe) and ``msic-drive``."""

__all__: list[str] = []

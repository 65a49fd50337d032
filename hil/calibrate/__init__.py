"""``msic-hil calibrate``'s session: excite, record (the drive's objects or an external log),
identify and design in a worker, cancel, play the table, verify."""

__all__: list[str] = []

"""What the master learns of a drive and sets up before anything moves: the link
(boot, SDO, PDO set-up from the drive's EDS), what the drive says of itself and the
verdict on a table, the table streamed, the bridge's options."""

__all__: list[str] = []

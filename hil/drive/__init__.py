"""The virtual CiA 402 drive: its axis, its CANopen node and services (SDO, PDO, NMT, EMCY,
resident moves), its bus loop, sensors and sensor log, firmware loaded from a header."""

__all__: list[str] = []

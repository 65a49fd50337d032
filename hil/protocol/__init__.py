"""CANopen itself, shared by both ends: the object dictionary and EDS, the CiA 402 state
machine, the msic drive's stop reasons, SDO aborts named, bus opening, bus load, a
fault-injecting bus, the acceleration guard on integer setpoints."""

__all__: list[str] = []

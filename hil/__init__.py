"""Hardware-in-the-loop over CAN: stream a drive table to a (virtual) CiA 402 drive.

``msic-hil stream`` (:mod:`msic_hil.cli.hil`) is the bridge; ``msic-drive``
(:mod:`msic_hil.cli.drive`) the virtual drive whose axis moves the simulated crane.
Both speak CANopen (CiA 301/402); the drive's objects are defined once, in
``hil/msic_drive.eds``.
"""

__all__: list[str] = []

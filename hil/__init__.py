"""Hardware-in-the-loop over CAN: stream a drive table to a (virtual) CiA 402 drive.

``msic-hil stream`` (:mod:`hil.cli`) is the bridge; ``msic-drive``
(:mod:`hil.drive_cli`) the virtual drive whose axis moves the simulated crane.
The frames are defined once, in ``hil/msic.dbc``.
"""

"""The paper's nominal case: every command's defaults, and the checks of its numbers.

``NOMINAL_FREQS`` are the natural frequencies (rad/s) the paper identified
from its 4 s free-response record (section 4.2.1): swing, first and second
sloshing mode at h/W = 0.1, l/H = 3.  ``NOMINAL_A_MAX`` (m/s^2),
``NOMINAL_V_MAX`` (the cruise velocity v_f, m/s) and ``NOMINAL_DISTANCE``
(m) are its move (section 4.2).
"""

from __future__ import annotations

__all__ = ["NOMINAL_A_MAX", "NOMINAL_DISTANCE", "NOMINAL_FREQS", "NOMINAL_V_MAX"]

NOMINAL_FREQS = (4.707, 6.275, 10.98)
NOMINAL_A_MAX = 1.0
NOMINAL_V_MAX = 0.4
NOMINAL_DISTANCE = 1.5

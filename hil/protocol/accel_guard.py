"""The drive's acceleration limit on integer setpoints, as tight as the counts allow.

A setpoint stream x_k (counts) is the true motion X(t_k) * counts_per_m rounded:
x_k = X_k + e_k, |e_k| <= 1/2.  For any motion with |a| <= a_max, the second
difference over a step of h ticks is an average of the acceleration with a
triangle kernel of area (h T)^2, so

    |X_k - 2 X_{k-h} + X_{k-2h}| <= a_max (h T)^2 counts_per_m = A h^2,

and the rounding adds at most |e_k - 2 e_{k-h} + e_{k-2h}| <= 2 counts.  The
guard checks |x_k - 2 x_{k-h} + x_{k-2h}| <= A h^2 + 2 for h = 1, 2, 4, ...
up to ``H_MAX``: no legal stream ever fails (the bound is exact), and a
stream at (1 + eps) a_max fails once eps A h^2 > 2, i.e. within
2 sqrt(2 / (eps A)) ticks of sustained excess.  A single-tick check (h = 1
only) would allow 2 counts of slack per tick: 3 a_max at 1 kHz and 1e6
counts/m, 200 a_max at 10 kHz.  With eps = 1 %: 32 ticks at 1 kHz, 512 ticks
(51 ms) at 10 kHz, 4 ticks at 100 Hz.
"""

from __future__ import annotations

from collections import deque

__all__ = ["AccelGuard", "H_MAX", "ROUNDING"]

H_MAX = 4096
_STEPS = tuple(1 << i for i in range(H_MAX.bit_length()))
ROUNDING = 2.0 + 1e-6
"""Counts: the rounding bound, plus float noise of tables computed in double."""


class AccelGuard:
    def __init__(self, a_counts: float) -> None:
        """``a_counts``: a_max * T^2 * counts_per_m, counts per tick^2."""
        self.a = a_counts
        self._x: deque[float] = deque(maxlen=2 * H_MAX + 1)

    def reset(self, position: float) -> None:
        """The axis at rest at ``position`` (enable): the history is that rest."""
        self._x.clear()
        self._x.extend((position, position))

    def admits(self, x: float) -> bool:
        """Whether ``x`` next keeps every windowed second difference within the bound."""
        hist = self._x
        n = len(hist)
        for h in _STEPS:
            if 2 * h > n:
                break
            if abs(x - 2 * hist[n - h] + hist[n - 2 * h]) > self.a * h * h + ROUNDING:
                return False
        return True

    def push(self, x: float) -> None:
        self._x.append(x)

"""Physical parameters of the suspended water-filled container (the paper's plant).

Defaults are the paper's Table 1 and section 3 (Alshaya et al., "Robust
multi-steps input command for liquid sloshing control"): a rigid steel link of
length ``l`` hinged at the jib (point A) holds, at its lower end, the top rim
of an open rectangular steel container of inner width ``W`` and height ``H``;
water of depth ``h`` (h/W = 0.1, l/H = 3 by default).  The model is planar
(the paper's 2D FEM): every mass is a cross-section times the out-of-plane
``depth``; there are no front and back walls.

Geometry of the steel, in the container frame (x across, z up from the inner
bottom, O at the inner bottom's centre):

- bottom plate: x in [-W/2, W/2], z in [-wall, 0];
- two side walls: thickness ``wall`` outside x = +-W/2, z in [-wall, H]
  (they cover the plate's edges);
- link: ``link_width`` wide, from the hinge A down to the rim z = H, so O lies
  ``l + H`` below A along the link axis.

:meth:`CraneParams.rigid_parts` gives the steel's mass properties about A, which
:mod:`msic.plant.model.slosh_model` couples to the liquid.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

from msic.errors import DesignError

__all__ = ["CraneParams", "RATIOS", "RigidPart"]


@dataclass(frozen=True)
class RigidPart:
    """A rigid body of the pendulum: mass, centroid and inertia, in the swinging frame.

    ``s`` is the centroid's distance below the hinge A along the link axis, ``x``
    its offset across; ``i_cm`` the moment of inertia about the centroid (kg m^2).
    """

    name: str
    mass: float
    s: float
    x: float
    i_cm: float

    @property
    def moment(self) -> float:
        """First moment about A along the axis, m s (kg m)."""
        return self.mass * self.s

    @property
    def inertia_a(self) -> float:
        """Moment of inertia about the hinge A (parallel axes)."""
        return self.i_cm + self.mass * (self.s**2 + self.x**2)


def _rect(name: str, rho: float, depth: float, bx: float, bz: float, s: float,
          x: float) -> RigidPart:
    """A bx-by-bz rectangle (in-plane) of the given depth: I_cm = m (bx^2 + bz^2) / 12."""
    m = rho * bx * bz * depth
    return RigidPart(name, m, s, x, m * (bx**2 + bz**2) / 12.0)


RATIOS = {"h_over_w": (0.01, 0.49), "l_over_h": (0.1, 100.0)}
"""The ranges ``CraneParams.from_ratios`` takes (h/W below H/W = 0.5: the tank holds it)."""


@dataclass(frozen=True)
class CraneParams:
    """The plant: container, link, liquid, gravity (SI units; defaults: Table 1)."""

    W: float = 0.25
    """Container inner width (m), in the direction of travel."""
    H: float = 0.125
    """Container inner height (m), inner bottom to rim."""
    wall: float = 0.005
    """Wall and bottom thickness (m)."""
    depth: float = 0.25
    """Out-of-plane depth of container, link and liquid (m)."""
    rho_steel: float = 7850.0
    l: float = 0.375  # noqa: E741 -- the paper's symbol for the link length
    """Link length (m), hinge A to the container's rim."""
    link_width: float = 0.005
    """Link thickness in the plane of swing (m)."""
    link_depth: float = 0.25
    """Link depth out of plane (m)."""
    h: float = 0.025
    """Liquid depth at rest (m)."""
    rho_liquid: float = 998.2
    g: float = 9.81

    def __post_init__(self) -> None:
        units = {"rho_steel": "kg/m^3", "rho_liquid": "kg/m^3", "g": "m/s^2"}
        for f in fields(self):
            v = getattr(self, f.name)
            unit = units.get(f.name, "m")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise DesignError(f.name, v, f"a positive number in {unit}")
            if not (math.isfinite(v) and v > 0):
                raise DesignError(f.name, float(v), f"a positive, finite number in {unit}")
            object.__setattr__(self, f.name, float(v))
        if self.h >= self.H:
            raise DesignError("h", self.h, f"a liquid depth below the container height "
                              f"H={self.H:g} m (the container would overflow)")
        if self.link_width > self.W + 2 * self.wall:
            raise DesignError("link_width", self.link_width,
                              f"at most the container's outer width {self.W + 2 * self.wall:g} m")
        if self.wall >= self.W / 2:
            raise DesignError("wall", self.wall, f"less than half the width W={self.W:g} m")

    @classmethod
    def from_ratios(cls, h_over_w: float = 0.1, l_over_h: float = 3.0, **kw: Any) -> CraneParams:
        """The paper's parametrization: h = (h/W) W and l = (l/H) H (the paper sweeps
        h/W 0.1-0.4 and l/H around 3; outside RATIOS the model's modes leave the range the
        designer takes, or the liquid is a film)."""
        for name, v in (("h_over_w", h_over_w), ("l_over_h", l_over_h)):
            lo, hi = RATIOS[name]
            if not lo <= v <= hi:      # NaN fails too
                raise DesignError(name.replace("_", "-"), v, f"a ratio from {lo:g} to {hi:g}")
        base = cls(**kw)
        return replace(base, h=h_over_w * base.W, l=l_over_h * base.H)

    def with_(self, **changes: Any) -> CraneParams:
        """A validated copy with some fields changed."""
        bad = set(changes) - {f.name for f in fields(self)}
        if bad:
            raise DesignError("parameter", sorted(bad)[0],
                              "one of " + ", ".join(f.name for f in fields(self)))
        return replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @property
    def hinge_to_bottom(self) -> float:
        """Distance from the hinge A to the inner bottom's centre O along the link, l + H."""
        return self.l + self.H

    @property
    def liquid_mass(self) -> float:
        return self.rho_liquid * self.W * self.h * self.depth

    def rigid_parts(self) -> tuple[RigidPart, ...]:
        """Link, side walls and bottom plate, with centroids measured from A."""
        d_o, t = self.hinge_to_bottom, self.wall
        wall_h = self.H + t
        parts = [
            _rect("link", self.rho_steel, self.link_depth, self.link_width, self.l,
                  self.l / 2, 0.0),
            _rect("bottom", self.rho_steel, self.depth, self.W, t, d_o + t / 2, 0.0),
        ]
        for side, x in (("left wall", -(self.W + t) / 2), ("right wall", (self.W + t) / 2)):
            # wall spans z in [-t, H]: centroid at z = (H - t) / 2 above O
            parts.append(_rect(side, self.rho_steel, self.depth, t, wall_h,
                               d_o - (self.H - t) / 2, x))
        return tuple(parts)

    @property
    def steel_mass(self) -> float:
        return sum(p.mass for p in self.rigid_parts())

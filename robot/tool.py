"""The brush: its frame on the flange, mass and collision capsule."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from robot.errors import ConfigError


@dataclass(frozen=True)
class Brush:
    """A straight brush mounted along the flange z axis.

    Attributes:
        length: flange face to bristle tip along flange z [m].
        mass: brush and holder mass [kg], lumped at ``com_fraction * length`` on the axis.
        radius: radius of the capsule enclosing the brush and holder [m].
        com_fraction: position of the centre of mass along the brush, 0 = flange.
        bristle_length: free bristle length at the tip [m]; the collision capsule stops this
            far short of the tip so pressing the bristles on the canvas is not a collision.
        holder_length: length at the flange end [m] that the link 5/6 shapes already cover
            (the capsule starts here, so the wrist's own housing is not a brush collision).
    """

    length: float = 0.120
    mass: float = 0.20
    radius: float = 0.012
    com_fraction: float = 0.35
    bristle_length: float = 0.020
    holder_length: float = 0.030
    #: radius of the free bristles' capsule [m]: half the widest mark the planner's brush
    #: model paints (7 mm, planner.settings.BrushModel), so the splayed tuft is inside it
    bristle_radius: ClassVar[float] = 0.0035

    def __post_init__(self) -> None:
        """Refuse a brush whose geometry or mass is no brush's.

        Raises:
            ConfigError: a value that is not finite, a length or radius that is not
                positive, a negative mass, ``com_fraction`` outside [0, 1], or a collision
                capsule of no length: ``holder_length + bristle_length + radius`` must be
                shorter than ``length`` (the capsule runs from the holder to the bristles,
                a radius short of them).
        """
        for name in ("length", "mass", "radius", "com_fraction", "bristle_length", "holder_length"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f"brush.{name}", f"expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"brush.{name}", f"must be finite, got {value!r}")
        for name in ("length", "radius"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"brush.{name}", f"must be positive, got {getattr(self, name)!r}")
        for name in ("mass", "bristle_length", "holder_length"):
            if getattr(self, name) < 0:
                raise ConfigError(
                    f"brush.{name}", f"must not be negative, got {getattr(self, name)!r}"
                )
        if not 0.0 <= self.com_fraction <= 1.0:
            raise ConfigError("brush.com_fraction", f"must be in [0, 1], got {self.com_fraction!r}")
        capsule = self.length - self.bristle_length - self.radius - self.holder_length
        if capsule <= 0:
            raise ConfigError(
                "brush",
                f"holder_length {self.holder_length:g} m + bristle_length "
                f"{self.bristle_length:g} m + radius {self.radius:g} m must be shorter than "
                f"length {self.length:g} m (the collision capsule runs between the holder "
                "and the bristles, a radius short of them)",
            )

    @property
    def flange_T_tcp(self) -> np.ndarray:
        """Homogeneous transform flange -> TCP (brush tip), 4x4: a pure offset along z."""
        T = np.eye(4)
        T[2, 3] = self.length
        return T

    @property
    def inertia_about_com(self) -> np.ndarray:
        """Thin-rod inertia about the COM in flange axes: ``m L^2 / 12`` across the axis
        (a tiny axial term keeps it positive definite) [kg m^2]."""
        across = self.mass * self.length**2 / 12.0
        return np.diag([across, across, 1e-7])

    @property
    def capsule_segment(self) -> tuple[np.ndarray, np.ndarray]:
        """End points of the brush collision capsule's segment in the flange frame [m]."""
        z0 = self.holder_length
        z1 = max(self.length - self.bristle_length - self.radius, z0)
        return np.array([0.0, 0.0, z0]), np.array([0.0, 0.0, z1])

    @property
    def bristle_segment(self) -> tuple[np.ndarray, np.ndarray]:
        """End points of the free bristles' capsule segment in the flange frame [m]: from the
        end of the brush capsule to the tip. Checked against obstacles only, never against
        the canvas and table it paints or the pots it dips into."""
        _, z1 = self.capsule_segment
        return z1.copy(), np.array([0.0, 0.0, max(self.length, float(z1[2]))])

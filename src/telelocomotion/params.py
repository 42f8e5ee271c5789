"""Body parameters: constants apart from state (the paper's Table ``paramtable``).

A :class:`Body` is an immutable record of the quantities that define a linear inverted
pendulum with line feet. The natural frequency ``omega = sqrt(g / h)`` is derived on access,
never stored, so it can never disagree with ``h`` and ``g``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from telelocomotion._validate import positive

__all__ = ["HUMAN", "STANDARD_GRAVITY", "TELLO", "Body"]

STANDARD_GRAVITY = 9.81
"""Gravity used by the paper's presets, m/s^2 (it reproduces Table I's omega to 0.01 s^-1)."""


@dataclass(frozen=True, slots=True)
class Body:
    """A LIP body with line feet.

    Attributes:
        name: label used in logs and figures.
        mass_kg: total mass ``m``.
        com_height_m: nominal CoM height ``h`` above the ground.
        foot_length_m: sagittal length of one foot ``l_f``.
        foot_width_m: frontal width of one foot ``w_f``.
        gravity_mps2: gravity ``g``.
    """

    name: str
    mass_kg: float
    com_height_m: float
    foot_length_m: float
    foot_width_m: float
    gravity_mps2: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "name":
                positive(f"{self.name}.{f.name}", getattr(self, f.name))

    @property
    def omega(self) -> float:
        """Natural frequency ``omega = sqrt(g/h)``, 1/s (``LIPeqmain``)."""
        return math.sqrt(self.gravity_mps2 / self.com_height_m)

    @property
    def weight_n(self) -> float:
        """Weight ``m g``, N; equals ``m h omega^2`` (equations.md section 1)."""
        return self.mass_kg * self.gravity_mps2

    @property
    def velocity_scale_mps(self) -> float:
        """Velocity unit of dynamic similarity, ``h omega = sqrt(g h)``, m/s."""
        return math.sqrt(self.gravity_mps2 * self.com_height_m)

    def with_(self, **changes: float | str) -> Body:
        """A copy with some fields changed, validated again."""
        return replace(self, **changes)


HUMAN = Body("human", mass_kg=75.0, com_height_m=1.20, foot_length_m=0.31, foot_width_m=0.11)
"""The paper's pilot (Table ``paramtable``): omega = 2.86 1/s."""

TELLO = Body("tello", mass_kg=20.2, com_height_m=0.55, foot_length_m=0.06, foot_width_m=0.03)
"""The humanoid Tello's reduced-order model (Table ``paramtable``): omega = 4.22 1/s."""

"""A steady wind as pilots and MAVLink give it (speed, and the compass direction it blows *from*) and as the
local ENU frame needs it (the velocity of the air, east and north).

``parse_wind("10,270")`` is the one reader of the ``SPEED,FROM_DEG`` text that ``gcs-planner --wind`` and
``sitl-bridge --wind`` take (the METAR convention: 270 is a westerly, blowing towards the east).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


class WindError(ValueError):
    """A wind text that is not ``SPEED,FROM_DEG`` with a finite, non-negative speed."""


@dataclass(frozen=True)
class Wind:
    """A steady wind: ``speed_m_s`` >= 0 blowing from compass ``from_deg`` in [0, 360)."""

    speed_m_s: float
    from_deg: float

    @property
    def east_north_m_s(self) -> tuple[float, float]:
        """The air's velocity (east, north) in m/s: a wind from 270 deg at 10 m/s is (10, 0)."""
        return wind_from_compass(self.speed_m_s, self.from_deg)

    @classmethod
    def from_east_north(cls, east_m_s: float, north_m_s: float) -> "Wind":
        """The wind whose air velocity is (east, north) m/s."""
        speed = math.hypot(east_m_s, north_m_s)
        from_deg = math.degrees(math.atan2(-east_m_s, -north_m_s)) % 360.0 if speed > 0.0 else 0.0
        return cls(speed, 0.0 if from_deg >= 360.0 else from_deg)

    def describe(self) -> str:
        """``'wind 10 m/s from 270 deg'``, or ``'no wind'``."""
        if self.speed_m_s == 0.0:
            return "no wind"
        return f"wind {self.speed_m_s:.3g} m/s from {self.from_deg:.0f} deg"


CALM = Wind(0.0, 0.0)


def wind_from_compass(speed_m_s: float, from_deg: float) -> tuple[float, float]:
    """Air velocity (east, north) in m/s of a wind of ``speed_m_s`` blowing *from* compass ``from_deg``."""
    b = math.radians(from_deg)
    # rounded to the nanometre per second, so that a wind from 90 deg is (-10, 0), not (-10, -6e-16)
    return round(-speed_m_s * math.sin(b), 9) + 0.0, round(-speed_m_s * math.cos(b), 9) + 0.0


def parse_wind(text: str) -> Wind:
    """``SPEED,FROM_DEG`` (m/s, compass degrees it blows from) -> Wind; WindError naming the text otherwise."""
    parts = text.split(",")
    try:
        speed, from_deg = (float(p) for p in parts)
    except ValueError:
        raise WindError(f"expected SPEED,FROM_DEG such as 5,270; got {text!r}") from None
    if not (math.isfinite(speed) and speed >= 0.0 and math.isfinite(from_deg)):
        raise WindError(f"wind speed must be >= 0 and the direction finite; got {text!r}")
    return Wind(speed, from_deg % 360.0)

"""How a mission is planned: the vehicle's limits and the planner's choices, in one value.

Every command (``plan``, ``upload-optimized-mission``, ``fly``) and every caller hands the planner one
:class:`PlanningOptions`; nothing is threaded through as loose keywords. Units SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from gcs_planner.planning.errors import PlanningError
from mavlink_mission.autopilots import AUTOPILOT_NAMES, Autopilot, autopilot_named

DEFAULT_SPEED_M_S = 30.0
"""Airspeed of the vehicle when neither the mission nor the caller says otherwise (m/s)."""
DEFAULT_ACCEL_LIMIT_M_S2 = 30.0
"""Lateral acceleration limit of the vehicle (m/s^2)."""
DEFAULT_AIRSPEED_RANGE_M_S = (15.0, 45.0)
"""Airspeeds the vehicle can hold (m/s): a SwitchBlade-class airframe (and the simulated vehicle). A speed the
mission asks for outside them is planned at the nearest one, and the run says so (its ``speed_source``): an
autopilot clamps the same request the same way (ArduPlane to ARSPD_FBW_MIN/MAX)."""
DEFAULT_CLIMB_RATE_M_S = 5.0
"""Climb rate assumed for a NAV_TAKEOFF (m/s): the simulated vehicle's limit, and ArduPlane's default
maximum climb rate (TECS_CLMB_MAX)."""
DEFAULT_TIME_WEIGHT = 50.0
"""The solver's time weight W_t in (m/s^2)^2 per second: a second of flight costs as much as a second of turning
at 10 m/s^2 (W_t = 1/2 a^2). The paper's cost has none (W_t = 0): its segment times only trade control energy,
which always falls as a leg gets longer, so sharp corners take their whole upper bound and the plan flies
slower than the mission as drawn."""
DEFAULT_TOLERANCE_M = 2.0
"""Default largest distance (m) of the dense optimized path from the timed mission's polyline."""
MIN_TOLERANCE_M = 0.05
"""Smallest decimation tolerance accepted (m)."""
DEFAULT_FENCE_MARGIN_M = 5.0
"""Default clearance (m) the plan keeps from every fence zone's boundary (``gcs_planner.planning.fencing``)."""
DEFAULT_AUTOPILOT = "ardupilot"
"""The firmware a timed mission is made for when neither the caller nor the mission file says."""
_AUTOPILOT_OF_FIRMWARE_TYPE = {3: "ardupilot", 12: "px4"}
"""A .plan's firmwareType (QGroundControl writes MAV_AUTOPILOT) -> autopilot name."""


@dataclass(frozen=True)
class PlanningOptions:
    """What the planner is told about the vehicle and asked to do.

    Attributes:
        tolerance_m: largest distance of the dense optimized path from the timed mission's polyline (m).
        speed_m_s: cruise airspeed before any DO_CHANGE_SPEED (m/s); None: the mission's cruise speed, else
            ``DEFAULT_SPEED_M_S``. The mission's DO_CHANGE_SPEED items still apply: the vehicle obeys them.
        accel_limit_m_s2: lateral acceleration limit (m/s^2).
        time_weight: the solver's W_t, cost per second of flight in (m/s^2)^2 (see DEFAULT_TIME_WEIGHT).
        climb_rate_m_s: climb rate of a takeoff (m/s), which sets the length of its climb-out.
        airspeed_range_m_s: (min, max) airspeed the vehicle holds; mission speeds outside are planned at the
            nearest bound, and the run's ``speed_source`` says so.
        anticipate_turns: inserted waypoints accept at the vehicle's turn radius (see ``timed_mission``).
        time_step_s: the node spacing aimed at (s).
        autopilot: the firmware the timed mission is for (``mavlink_mission.autopilots``: ``ardupilot`` or
            ``px4``): its items are emitted as that autopilot stores them, and its flight rules (acceptance,
            loiter radius and exit, takeoff, speed types) are what the schedule predicts. None: the mission
            file's (a .plan's firmwareType), else ``DEFAULT_AUTOPILOT`` (see ``for_mission``).
        wind_m_s: the steady wind the plan is made for, (east, north) m/s, the direction the air moves
            toward: the solver flies the turns in the air and times the legs over the ground, and the schedule
            is in ground time. (0, 0): still air.
        fence_margin_m: clearance kept from every zone of the mission's fence (m; ``planning.fencing``).
        max_items: items the timed mission may use (``planning.item_budget``); None: the autopilot's capacity.
    """

    tolerance_m: float = DEFAULT_TOLERANCE_M
    speed_m_s: float | None = None
    accel_limit_m_s2: float = DEFAULT_ACCEL_LIMIT_M_S2
    time_weight: float = DEFAULT_TIME_WEIGHT
    climb_rate_m_s: float = DEFAULT_CLIMB_RATE_M_S
    airspeed_range_m_s: tuple[float, float] = DEFAULT_AIRSPEED_RANGE_M_S
    anticipate_turns: bool = True
    time_step_s: float = 0.1
    autopilot: str | None = None
    wind_m_s: tuple[float, float] = (0.0, 0.0)

    @property
    def wind_speed_m_s(self) -> float:
        """The planning wind's speed (m/s)."""
        return math.hypot(float(self.wind_m_s[0]), float(self.wind_m_s[1]))
    fence_margin_m: float = DEFAULT_FENCE_MARGIN_M
    max_items: int | None = None

    @property
    def autopilot_model(self) -> Autopilot:
        """The :class:`mavlink_mission.autopilots.Autopilot` named by ``autopilot`` (the default if None)."""
        return autopilot_named(self.autopilot or DEFAULT_AUTOPILOT)

    def for_mission(self, firmware_type: int | None) -> "PlanningOptions":
        """These options with ``autopilot`` settled: as given, else the one a .plan's ``firmware_type``
        (MAV_AUTOPILOT) names, else ``DEFAULT_AUTOPILOT``."""
        if self.autopilot is not None:
            return self
        return replace(self, autopilot=_AUTOPILOT_OF_FIRMWARE_TYPE.get(firmware_type, DEFAULT_AUTOPILOT))

    def validate(self) -> None:
        """PlanningError naming the first option that no plan can be made with."""
        positive = {"accel_limit_m_s2": ("lateral acceleration limit", "m/s^2"), "time_step_s": ("time step", "s"),
                    "climb_rate_m_s": ("climb rate", "m/s")}
        for name, (what, unit) in positive.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlanningError(f"{what} must be positive, got {value!r} {unit}")
        if self.speed_m_s is not None and not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0.0):
            raise PlanningError(f"speed must be positive, got {self.speed_m_s!r} m/s")
        if not (math.isfinite(self.time_weight) and self.time_weight >= 0.0):
            raise PlanningError(f"time weight must be non-negative, got {self.time_weight!r}")
        low, high = self.airspeed_range_m_s
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
            raise PlanningError(f"airspeed range must be 0 < min <= max, got {low!r}, {high!r} m/s")
        wind = tuple(float(w) for w in self.wind_m_s)
        if len(wind) != 2 or not all(math.isfinite(w) for w in wind):
            raise PlanningError(f"wind must be (east, north) in m/s, got {self.wind_m_s!r}")
        if self.autopilot is not None and self.autopilot not in AUTOPILOT_NAMES:
            raise PlanningError(f"unknown autopilot {self.autopilot!r}; choose one of {', '.join(AUTOPILOT_NAMES)}")
        if not (math.isfinite(self.fence_margin_m) and self.fence_margin_m >= 0.0):
            raise PlanningError(f"fence margin must be non-negative, got {self.fence_margin_m!r} m")
        if not (math.isfinite(self.tolerance_m) and self.tolerance_m >= MIN_TOLERANCE_M):
            raise PlanningError(f"decimation tolerance must be at least {MIN_TOLERANCE_M} m, got "
                                f"{self.tolerance_m!r} m")

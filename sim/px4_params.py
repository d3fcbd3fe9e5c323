"""The PX4 parameters the stub honours, with PX4's names, types and defaults.

Each is read by the stub's rules (``sim/autopilot.py``); ``docs/px4-fidelity.md`` says where
PX4 defines it. Integer parameters travel as PX4 sends them, bytewise in PARAM_VALUE's float
(``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``), which MAVSDK and QGroundControl expect from
a PX4. Values live for the run, like a SITL instance's without a parameter file.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass


@dataclass(frozen=True)
class Param:
    default: float
    integer: bool = False
    low: float = -math.inf
    high: float = math.inf


PARAMS: dict[str, Param] = {
    # offboard (commander)
    "COM_OF_LOSS_T": Param(1.0, low=0.0, high=60.0),
    "COM_OBL_RC_ACT": Param(0, True, 0, 7),
    # failsafe (commander)
    "COM_FAIL_ACT_T": Param(5.0, low=0.0, high=25.0),
    "COM_POS_FS_DELAY": Param(1.0, low=1.0, high=100.0),
    "COM_RC_LOSS_T": Param(0.5, low=0.0, high=35.0),
    "NAV_RCL_ACT": Param(2, True, 0, 6),
    "COM_RCL_EXCEPT": Param(0, True, 0, 7),
    "COM_LOW_BAT_ACT": Param(0, True, 0, 3),
    "COM_DISARM_LAND": Param(2.0, low=-1.0, high=20.0),
    "COM_ARM_WO_GPS": Param(1, True, 0, 1),
    # battery (battery_status, SITL's battery simulator)
    "BAT_LOW_THR": Param(0.15, low=0.12, high=0.5),
    "BAT_CRIT_THR": Param(0.07, low=0.05, high=0.5),
    "BAT_EMERGEN_THR": Param(0.05, low=0.03, high=0.5),
    "SIM_BAT_DRAIN": Param(60.0, low=1.0, high=86400.0),
    "SIM_BAT_MIN_PCT": Param(50.0, low=0.0, high=100.0),
    # takeoff and land (navigator, mc_pos_control)
    "MIS_TAKEOFF_ALT": Param(2.5, low=0.0, high=500.0),
    "MPC_LAND_SPEED": Param(0.7, low=0.6, high=10.0),
    # return (navigator RTL)
    "RTL_RETURN_ALT": Param(60.0, low=0.0, high=1000.0),
    "RTL_DESCEND_ALT": Param(30.0, low=0.0, high=1000.0),
    # geofence (navigator geofence)
    "GF_ACTION": Param(2, True, 0, 5),
    "GF_MAX_HOR_DIST": Param(0.0, low=0.0, high=10000.0),
    "GF_MAX_VER_DIST": Param(0.0, low=0.0, high=10000.0),
    # manual flight (mc_pos_control, manual_control)
    "MPC_VEL_MANUAL": Param(10.0, low=3.0, high=20.0),
    "MPC_Z_VEL_MAX_UP": Param(3.0, low=0.5, high=8.0),
    "MPC_Z_VEL_MAX_DN": Param(1.5, low=0.5, high=4.0),
    # identity and failure injection
    "MAV_SYS_ID": Param(1, True, 1, 250),
    "SYS_FAILURE_EN": Param(0, True, 0, 1),
}
ORDER = sorted(PARAMS)


def to_wire(name: str, value: float) -> float:
    """The float PARAM_VALUE carries for ``value`` (an integer's bytes, as PX4 sends them)."""
    if not PARAMS[name].integer:
        return value
    (wire,) = struct.unpack("<f", struct.pack("<i", int(value)))
    return float(wire)


def from_wire(name: str, wire: float) -> float:
    """The value a PARAM_SET's float stands for (an integer arrives bytewise)."""
    if not PARAMS[name].integer:
        return wire
    (value,) = struct.unpack("<i", struct.pack("<f", wire))
    return float(value)


def check(name: str, value: float) -> str | None:
    """Why ``name`` cannot be set to ``value`` (not a parameter here, not a number, outside
    PX4's documented range), or None."""
    p = PARAMS.get(name)
    if p is None:
        return f"{name} is not a PX4 parameter the stub honours"
    if not math.isfinite(value):
        return f"{name}: {value} is not a number"
    if not p.low <= value <= p.high:
        return f"{name}: {value:g} is outside [{p.low:g}, {p.high:g}]"
    return None

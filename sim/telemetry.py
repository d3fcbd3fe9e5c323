"""The autopilot stub's telemetry as PX4's MAVLink streams encode it (``docs/mavsdk4.md``).

:func:`send_message` reads the stub's state and writes the one message asked for. Without a
position estimate PX4 sends no LOCAL_POSITION_NED, GLOBAL_POSITION_INT or ODOMETRY (its streams
skip invalid estimates) and GPS_RAW_INT reports no fix.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

if TYPE_CHECKING:
    from sim.autopilot import Autopilot

SENSORS = 0x1 | 0x2 | 0x4 | 0x8  # gyro, accel, mag, baro
GPS = 0x20
CELLS = 4
"""A 4S battery: 4.2 V a cell full, 3.5 V empty."""
NAN_COVARIANCE = [math.nan] + [0.0] * 20


def send_message(ap: Autopilot, mav: Any, message_id: int, now: float) -> None:
    """Encode ``message_id`` from ``ap``'s state onto ``mav`` (nothing if PX4 would not)."""
    boot_ms = int((now - ap.boot) * 1e3) & 0xFFFFFFFF
    s = ap.state
    (n, e, d), (vn, ve, vd) = s.position, s.velocity
    fix = ap.position_valid
    if message_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
        mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            ap.base_mode,
            ap.mode,
            ap.system_status,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED and fix:
        mav.local_position_ned_send(boot_ms, n, e, d, vn, ve, vd)
    elif message_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and fix:
        lat, lon = ap.geodetic(n, e)
        heading = round(math.degrees(s.yaw) * 100) % 36000
        mav.global_position_int_send(
            boot_ms,
            lat,
            lon,
            round((ap.config.origin_alt_m - d) * 1e3),
            round(-d * 1e3),
            round(vn * 100),
            round(ve * 100),
            round(vd * 100),
            heading,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_ODOMETRY and fix:
        half = s.yaw / 2
        mav.odometry_send(
            int((now - ap.boot) * 1e6),
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD,
            n,
            e,
            d,
            [math.cos(half), 0.0, 0.0, math.sin(half)],
            vn * math.cos(s.yaw) + ve * math.sin(s.yaw),
            -vn * math.sin(s.yaw) + ve * math.cos(s.yaw),
            vd,
            0.0,
            0.0,
            0.0,
            NAN_COVARIANCE,
            NAN_COVARIANCE,
            0,
            mavlink.MAV_ESTIMATOR_TYPE_GPS,
            100,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:
        lat, lon = ap.geodetic(n, e)
        speed = math.hypot(vn, ve)
        mav.gps_raw_int_send(
            int((now - ap.boot) * 1e6),
            mavlink.GPS_FIX_TYPE_3D_FIX if fix else mavlink.GPS_FIX_TYPE_NO_FIX,
            lat if fix else 0,
            lon if fix else 0,
            round((ap.config.origin_alt_m - d) * 1e3) if fix else 0,
            70 if fix else 0xFFFF,
            120 if fix else 0xFFFF,
            round(speed * 100) if fix else 0xFFFF,
            round(math.degrees(math.atan2(ve, vn)) * 100) % 36000 if speed > 0.1 else 0xFFFF,
            10 if fix else 0,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
        throttle = 0 if not ap.armed else 50
        mav.vfr_hud_send(
            0.0,
            math.hypot(vn, ve),
            round(math.degrees(s.yaw)) % 360,
            throttle,
            ap.config.origin_alt_m - d,
            -vd,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
        an, ae = s.acceleration[0], s.acceleration[1]
        forward = an * math.cos(s.yaw) + ae * math.sin(s.yaw)
        right = -an * math.sin(s.yaw) + ae * math.cos(s.yaw)
        mav.attitude_send(
            boot_ms, math.atan2(right, 9.81), -math.atan2(forward, 9.81), s.yaw, 0.0, 0.0, 0.0
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
        present = SENSORS | GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        health = SENSORS | (GPS if fix else 0)
        health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK if ap.prearm_ok else 0
        mav.sys_status_send(
            present,
            present,
            health,
            0,
            round(_voltage(ap.battery) * 1000),
            1000 if ap.armed else 50,
            round(ap.battery * 100),
            0,
            0,
            0,
            0,
            0,
            0,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
        cell = round(_voltage(ap.battery) / CELLS * 1000)
        mav.battery_status_send(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            2500,
            [cell] * CELLS + [0xFFFF] * 6,
            1000 if ap.armed else 50,
            -1,
            -1,
            round(ap.battery * 100),
            0,
            _charge_state(ap),
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, ap.landed_state)
    elif message_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        hn, he = ap.config.start
        lat, lon = ap.geodetic(hn, he)
        mav.home_position_send(
            lat,
            lon,
            round(ap.config.origin_alt_m * 1e3),
            hn,
            he,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
        )
    elif message_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        capabilities = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        )
        mav.autopilot_version_send(
            capabilities,
            0x010E0000,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            ap.config.sysid,
        )


def _voltage(remaining: float) -> float:
    return CELLS * (3.5 + 0.7 * remaining)


def _charge_state(ap: Autopilot) -> int:
    p = ap.params
    if ap.battery < p["BAT_EMERGEN_THR"]:
        return int(mavlink.MAV_BATTERY_CHARGE_STATE_EMERGENCY)
    if ap.battery < p["BAT_CRIT_THR"]:
        return int(mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL)
    if ap.battery < p["BAT_LOW_THR"]:
        return int(mavlink.MAV_BATTERY_CHARGE_STATE_LOW)
    return int(mavlink.MAV_BATTERY_CHARGE_STATE_OK)

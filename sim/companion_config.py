"""The companion's configuration for flying a scenario: the vehicle's size and limits, the goal."""

from __future__ import annotations

from typing import Any

from companion.shell.config import CompanionConfig
from sim.ros_sensor import companion_sensor
from sim.scenario import Scenario
from sim.udp_links import ports


def companion_config(
    scenario: Scenario, instance: int = 0, endpoint: str | None = None, **sections: Any
) -> CompanionConfig:
    """What ``configs/sim.toml`` says, for ``scenario`` and simulator ``instance`` (its MAVLink
    port), connecting to Zenoh at ``endpoint``; ``sections`` override tables key by key."""
    v = scenario.vehicle
    data: dict[str, Any] = {
        "vehicle": {
            "id": f"drone{instance}",
            "radius_m": v.radius_m,
            "altitude_m": v.altitude_m,
            "auto_arm": True,
        },
        "mavlink": {  # loopback only; the stub of instance i is system 1 + i
            "url": f"udpin://127.0.0.1:{ports(instance)[1]}",
            "system_id": 1 + instance,
        },
        "zenoh": {"connect": [endpoint] if endpoint else []},
        "governor": {"max_speed_mps": v.max_speed_mps, "max_accel_mps2": v.max_accel_mps2},
        "navigator": {"cruise_speed_mps": min(2.0, v.max_speed_mps)},
        "mission": {"goal": list(scenario.goal.position)},
    }
    if scenario.sensor.ros is not None:  # the simulated lidar, as a ROS 2 user configures one
        lidar = companion_sensor(scenario.sensor, f"drone{instance}")
        data["ros"] = {"sensors": [lidar.model_dump()]}
    if scenario.sensor.mavlink == "obstacle_distance":  # PX4 would stream our own sectors back
        data["mavlink"] |= {"sensors": ["OBSTACLE_DISTANCE"], "obstacle_distance_hz": 0.0}
    for name, values in sections.items():
        data[name] = data.get(name, {}) | values
    return CompanionConfig.model_validate(data)

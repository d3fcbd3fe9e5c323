"""What real time does to the core, reproduced on lockstep's simulated clock, seeded.

A profile says how the sensor's scans drift (a random phase, each period off by up to
``sensor_jitter`` of itself), how long a report takes to arrive after the sensor's own latency
(``report_latency_s`` mean, an exponential tail of ``report_jitter_s``), how many are lost or
overtaken by the next one, how old the telemetry is (a ``telemetry_period_s`` stream, like PX4's
50 Hz LOCAL_POSITION_NED, plus its latency), and how the control tick keeps time (gaussian
``tick_jitter_s``; now and then an overrun that takes several periods, during which the
autopilot keeps the last setpoint and the daemon's stall guard brakes after ``stall_s``).

``realistic`` is this machine on loopback, measured by ``benchmarks/timing.py`` over three
real-time U-trap flights (2 cores): tick intervals 0.71 ms standard deviation, no overrun in
1500 ticks (at most 0.2 % then, one of two periods here); report transport (arrival on the
daemon's clock, less the stamp and the sensor's own latency) p50 1.7 ms, p99 3.6 ms (1.2 ms plus
an exponential tail of 0.65 ms: p50 1.65, p99 4.2); none lost or out of order; telemetry from
``docs/mavsdk4.md`` (a 50 Hz stream, 0.4-0.6 ms to MAVSDK at p50). ``harsh`` is a busy small
companion computer: ten times the latency, lost and late reports, long overruns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Timing:
    name: str
    sensor_jitter: float = 0.0
    """Each sensor period is off by up to this fraction of itself (uniform)."""
    sensor_phase: bool = False
    """The first scan at a random point of the first period (not with the first tick)."""
    report_latency_s: float = 0.0
    """Transport, beyond the sensor's own latency: the minimum [s]..."""
    report_jitter_s: float = 0.0
    """...plus an exponential tail of this mean [s]."""
    report_loss: float = 0.0
    report_reorder: float = 0.0
    """Probability a report is held back a sensor period, so the next overtakes it."""
    telemetry_period_s: float = 0.0
    """Telemetry is sampled this often (0: the state at every tick) [s]."""
    telemetry_latency_s: float = 0.0
    telemetry_jitter_s: float = 0.0
    tick_jitter_s: float = 0.0
    """Standard deviation of a tick's start about its schedule [s]."""
    overrun_probability: float = 0.0
    """Per tick: it takes several periods instead of one."""
    overrun_periods: tuple[int, int] = (2, 3)
    """How many periods an overrun takes, drawn uniformly in this range (inclusive)."""

    def latency(self, rng: np.random.Generator, fixed: float, tail: float) -> float:
        return fixed + (float(rng.exponential(tail)) if tail > 0 else 0.0)


PROFILES = {
    "ideal": Timing("ideal"),
    "realistic": Timing(
        "realistic",
        sensor_jitter=0.02,
        sensor_phase=True,
        report_latency_s=0.0012,
        report_jitter_s=0.00065,
        report_loss=0.0,
        telemetry_period_s=0.02,
        telemetry_latency_s=0.0004,
        telemetry_jitter_s=0.0003,
        tick_jitter_s=0.0007,
        overrun_probability=0.002,
        overrun_periods=(2, 2),
    ),
    "harsh": Timing(
        "harsh",
        sensor_jitter=0.1,
        sensor_phase=True,
        report_latency_s=0.005,
        report_jitter_s=0.015,
        report_loss=0.05,
        report_reorder=0.02,
        telemetry_period_s=0.02,
        telemetry_latency_s=0.005,
        telemetry_jitter_s=0.005,
        tick_jitter_s=0.005,
        overrun_probability=0.03,
        overrun_periods=(2, 7),
    ),
}
"""The profiles by name; ``companion sim --lockstep --timing NAME``."""

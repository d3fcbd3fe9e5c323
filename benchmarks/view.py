"""The control tick with the live view on and a Foxglove client connected, against the view off.

The real daemon (real MAVSDK, real Zenoh on loopback) flies the forest in real time; with the
view on, a client in its own process (as Foxglove's app is) subscribes to every channel and
reads everything sent. The daemon's own tick times (what ``status.loop`` reports: the core, the
setpoint, the publications and the scene sinks) are taken over 15 s of navigation. Off and on
alternate, 3 flights each; the figures are medians over the flights. Run:
``python benchmarks/view.py``.
"""

from __future__ import annotations

import asyncio
import json
import statistics
import subprocess
import sys
import time

import numpy as np

from companion.core.mission import Mode
from companion.shell.live_view import TOPICS, LiveView
from sim import realtime
from sim.scenario import load, resolve

INSTANCE = 38
WINDOW_S = 15.0
RUNS = 3


async def client(url: str) -> None:
    """Subscribe to every channel and read until killed; print the bytes read at each second."""
    import websockets

    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:  # type: ignore[list-item]
        channels: dict[int, str] = {}
        received = 0
        while True:
            frame = await ws.recv()
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise":
                    subs = []
                    for channel in message["channels"]:
                        channels[channel["id"]] = channel["topic"]
                        subs.append({"id": channel["id"], "channelId": channel["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    if set(channels.values()) >= set(TOPICS):
                        print("subscribed", flush=True)
            else:
                received += len(frame)
                print(received, flush=True)


async def flight(view: bool) -> tuple[float, float, int]:
    """p50 and p99 of the daemon's tick [ms] over the window, and the bytes the client read."""
    scenario, world = load(resolve("forest"))
    live = LiveView(0) if view else None
    watcher = None
    try:
        if live is not None:
            watcher = subprocess.Popen(
                [sys.executable, __file__, "--client", live.url],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert watcher.stdout is not None
            while watcher.stdout.readline().strip() != "subscribed":
                pass
        async with realtime.flying(
            scenario, world, INSTANCE, on_scene=live.show if live else None
        ) as f:
            while f.daemon.core.mission.mode != Mode.NAVIGATING:
                await asyncio.sleep(0.1)
            f.daemon.stats.ticks.clear()
            await asyncio.sleep(WINDOW_S)
            ticks = list(f.daemon.stats.ticks)
        read = 0
        if watcher is not None:
            watcher.kill()
            out, _ = watcher.communicate()
            numbers = [int(x) for x in out.split() if x.isdigit()]
            read = numbers[-1] if numbers else 0
        return float(np.median(ticks)), float(np.percentile(ticks, 99)), read
    finally:
        if live is not None:
            live.close()
        if watcher is not None and watcher.poll() is None:
            watcher.kill()


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--client":
        asyncio.run(client(sys.argv[2]))
        return
    results: dict[bool, list[tuple[float, float, int]]] = {False: [], True: []}
    began = time.monotonic()
    for run in range(RUNS):
        for view in (False, True):
            results[view].append(asyncio.run(flight(view)))
            p50, p99, read = results[view][-1]
            rate = f", client read {read / WINDOW_S / 1e3:.0f} kB/s" if view else ""
            print(
                f"  run {run + 1}, view {'on ' if view else 'off'}: tick p50 {p50:.2f} ms, "
                f"p99 {p99:.2f} ms{rate}  ({time.monotonic() - began:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    off = [statistics.median(r[i] for r in results[False]) for i in (0, 1)]
    on = [statistics.median(r[i] for r in results[True]) for i in (0, 1)]
    print(
        f"daemon tick, forest, real time, {RUNS} flights each: view off p50 {off[0]:.2f} ms, "
        f"p99 {off[1]:.2f} ms; view on with a client p50 {on[0]:.2f} ms, p99 {on[1]:.2f} ms; "
        f"p99 ratio on/off {on[1] / off[1]:.2f}"
    )


if __name__ == "__main__":
    main()

"""A MAVSDK script written as MAVSDK's examples are: connect, wait for health and home, read the
version, arm, watch the vehicle drive, disarm. Every wait is bounded; exit 0 once disarmed.

usage: python tests/mavsdk_example.py [udpin://127.0.0.1:14550]
(`tpfc sim car` sends to the ground station at 14550; `tpfc control --scenario car` flies it.)
"""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Awaitable, Callable

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def until(what: str, check: Callable[[], Awaitable[bool]], timeout_s: float) -> None:
    """Poll `check` twice a second until it holds; SystemExit naming `what` after `timeout_s`."""
    for _ in range(int(timeout_s * 2)):
        if await check():
            print(f"-- {what}", flush=True)
            return
        await asyncio.sleep(0.5)
    raise SystemExit(f"{what}: not within {timeout_s:g} s")


async def main(url: str) -> int:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        print("Waiting for drone to connect...", flush=True)
        drone = await mavsdk.first_autopilot(timeout_s=30.0)
        if drone is None:
            raise SystemExit("no autopilot heard")
        telemetry, action, info = TelemetryAsync(drone), ActionAsync(drone), InfoAsync(drone)
        await until("health all ok", telemetry.health_all_ok, 30)
        home = await telemetry.home()
        print(f"-- home {home.latitude_deg:.6f} {home.longitude_deg:.6f}", flush=True)
        version = await info.get_version()
        print(f"-- version {version.flight_sw_major}.{version.flight_sw_minor}.{version.flight_sw_patch}")
        print(
            f"-- landed {(await telemetry.landed_state()).name}, mode {(await telemetry.flight_mode()).name}"
        )

        async def armable() -> bool:
            return (await telemetry.health()).is_armable

        await until("armable (the companion has planned)", armable, 120)
        await action.arm()
        await until("armed", telemetry.armed, 10)
        start = await telemetry.position()
        await asyncio.sleep(3.0)
        moved = await telemetry.position()
        print(f"-- drove {1e5 * abs(moved.latitude_deg - start.latitude_deg):.2f} m north", flush=True)
        await action.disarm()

        async def disarmed() -> bool:
            return not await telemetry.armed()

        await until("disarmed", disarmed, 10)
    return 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main(sys.argv[1] if len(sys.argv) > 1 else "udpin://127.0.0.1:14550")))

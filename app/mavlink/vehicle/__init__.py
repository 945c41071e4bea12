"""`tpfc sim`: the PyBullet simulation as a MAVLink 2 vehicle (system 1, autopilot component).

Cut into services the way MAVProxy's modules and MAVSDK's server plugins are: the router
(`router`), the parameter server (`param_server`), the command handler (`commands`), the
telemetry scheduler (`streams`), the pre-arm check (`prearm`), the arming and failsafe state
machine (`arming`), the episode recorder (`recorder`) and the mission server
(`tpfc.app.mavlink.vehicle.mission`); `core.Vehicle` composes them around the PyBullet plant.

Disarmed, the world stands still; arming resets it to the scenario's start and begins an episode
of N control periods. In lockstep the vehicle advances one period only when the control stamped
with the current state's `time_usec` arrives; in real time it advances on the wall clock and
holds each control for one period. Armed with no control for FS_TIMEOUT seconds → failsafe.
"""

from tpfc.app.mavlink.vehicle.core import COMPONENT, SYSTEM, SimOptions, Vehicle

__all__ = ["COMPONENT", "SYSTEM", "SimOptions", "Vehicle"]

"""The Gymnasium ids of the scenarios' worlds, registered whenever `tpfc` is imported.

Gymnasium 1.x has no entry-point plugins: a package registers its ids when it is imported, and
`gymnasium.make("tpfc:tpfc/Car-v0")` imports `tpfc` itself. Registration names the environment
class by string, so nothing of PyBullet loads until an environment is made.
"""

from __future__ import annotations

from tpfc.app.domain.vehicles import VehicleKind

# one id per kind, on the bundled scenario of the kind's name
ENV_SCENARIOS = {kind.gym_id: kind.model for kind in VehicleKind}
ENTRY_POINT = "tpfc.app.gym.env:TPFCWorldEnv"


def register_envs() -> None:
    """Register the ids with Gymnasium if it is installed (later calls change nothing)."""
    try:
        import gymnasium
    except ImportError:  # Gymnasium is a dependency, but a stripped environment should still import tpfc
        return
    for env_id, scenario in ENV_SCENARIOS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=ENTRY_POINT, kwargs={"scenario": scenario})

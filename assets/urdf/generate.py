"""Regenerate the vehicle URDFs (run once; the .urdf files are committed).

Dimensions come from the planning models' parameters, so the planner and the physics agree:
the car's base frame is its rear-axle centre (the kinematic model's (x, y)), the front axle is
L ahead, each trailer hitches at the axle centre of the body it follows and has its own axle d
behind the hitch; the quadrotor's rotors sit at `arm` on the body axes ('+' configuration).
`tests/test_physics.py` reads the files back and checks them against the bundled scenarios.
"""

from __future__ import annotations

from pathlib import Path

from tpfc.controllers.models import QUADROTOR_DEFAULTS

HERE = Path(__file__).parent
WHEEL_R, WHEEL_W, TRACK = 0.05, 0.04, 0.24
STEER_STOP = 1.4  # rad, the knuckles' joint limit: beyond the inner wheel's Ackermann angle at the
# physics' 0.8 rad steering stop (about 1.02 rad), so the servos, not the joints, limit steering


def box_inertia(m: float, x: float, y: float, z: float) -> str:
    return (
        f'<inertia ixx="{m * (y * y + z * z) / 12:.6g}" iyy="{m * (x * x + z * z) / 12:.6g}" '
        f'izz="{m * (x * x + y * y) / 12:.6g}" ixy="0" ixz="0" iyz="0"/>'
    )


def link_box(
    name: str,
    mass: float,
    size: tuple[float, float, float],
    xyz: tuple[float, float, float],
    rgba: str = "0.2 0.4 0.8 1",
) -> str:
    s = " ".join(f"{v:.6g}" for v in size)
    o = " ".join(f"{v:.6g}" for v in xyz)
    return f"""  <link name="{name}">
    <inertial><origin xyz="{o}"/><mass value="{mass}"/>{box_inertia(mass, *size)}</inertial>
    <visual><origin xyz="{o}"/><geometry><box size="{s}"/></geometry><material name="{name}_m"><color rgba="{rgba}"/></material></visual>
    <collision><origin xyz="{o}"/><geometry><box size="{s}"/></geometry></collision>
  </link>
"""


def wheel_link(name: str, mass: float = 0.1) -> str:
    i_axis, i_side = mass * WHEEL_R**2 / 2, mass * (3 * WHEEL_R**2 + WHEEL_W**2) / 12
    return f"""  <link name="{name}">
    <inertial><mass value="{mass}"/><inertia ixx="{i_side:.6g}" iyy="{i_axis:.6g}" izz="{i_side:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="{WHEEL_R}" length="{WHEEL_W}"/></geometry><material name="{name}_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="{WHEEL_R}" length="{WHEEL_W}"/></geometry></collision>
  </link>
"""


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    axis: str = "0 1 0",
    limit: str = "",
) -> str:
    o = " ".join(f"{v:.6g}" for v in xyz)
    return f"""  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/><child link="{child}"/><origin xyz="{o}"/><axis xyz="{axis}"/>{limit}
  </joint>
"""


def car_body(L: float, mass: float = 3.5) -> str:
    """Chassis with rear drive wheels and steered front wheels; base frame = rear axle centre."""
    parts = [link_box("chassis", mass, (L + 0.1, 0.2, 0.05), (L / 2, 0, 0.02))]
    for side, y in (("left", TRACK / 2), ("right", -TRACK / 2)):
        parts.append(wheel_link(f"rear_{side}_wheel"))
        parts.append(joint(f"rear_{side}_drive", "continuous", "chassis", f"rear_{side}_wheel", (0, y, 0)))
        parts.append(link_box(f"front_{side}_knuckle", 0.05, (0.02, 0.02, 0.02), (0, 0, 0)))
        parts.append(
            joint(
                f"front_{side}_steer",
                "revolute",
                "chassis",
                f"front_{side}_knuckle",
                (L, y, 0),
                "0 0 1",
                f'<limit lower="{-STEER_STOP}" upper="{STEER_STOP}" effort="20" velocity="10"/>',
            )
        )
        parts.append(wheel_link(f"front_{side}_wheel"))
        parts.append(
            joint(
                f"front_{side}_roll", "continuous", f"front_{side}_knuckle", f"front_{side}_wheel", (0, 0, 0)
            )
        )
    return "".join(parts)


def trailer(index: int, parent: str, hitch: tuple[float, float, float], d: float, mass: float = 1.0) -> str:
    """A trailer hitched at `hitch` (in the parent's frame), its axle d behind the hitch.

    The hitch turns in yaw (`hitch{index}`, the model's hitch angle) and pitch (through a light
    yoke), as a tow ball does: each trailer then rests on its hitch and its own axle, so the
    wheel loads are determinate. With a hitch rigid in pitch the whole train is one rigid body
    on eight wheels, and the solver may leave the driven rear wheels with no load (no traction).
    """
    name, yoke = f"trailer{index}", f"hitch{index}_yoke"
    parts = [
        link_box(name, mass, (d, 0.16, 0.04), (-d / 2, 0, 0.02), "0.8 0.5 0.2 1"),
        f"""  <link name="{yoke}">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
""",
        joint(f"hitch{index}", "continuous", parent, yoke, hitch, "0 0 1"),
        joint(f"hitch{index}_pitch", "continuous", yoke, name, (0, 0, 0)),
    ]
    for side, y in (("left", TRACK / 2), ("right", -TRACK / 2)):
        parts.append(wheel_link(f"{name}_{side}_wheel"))
        parts.append(joint(f"{name}_{side}_roll", "continuous", name, f"{name}_{side}_wheel", (-d, y, 0)))
    return "".join(parts)


def quadrotor() -> str:
    q = QUADROTOR_DEFAULTS
    half = 0.08  # collision half-height: resting on the ground puts the body centre at z = 0.08
    parts = [
        f"""  <link name="body">
    <inertial><mass value="{q["mass"]}"/><inertia ixx="{q["Ixx"]}" iyy="{q["Iyy"]}" izz="{q["Izz"]}" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.18 0.18 0.05"/></geometry><material name="body_m"><color rgba="0.3 0.3 0.3 1"/></material></visual>
    <collision><geometry><box size="0.18 0.18 {2 * half}"/></geometry></collision>
  </link>
"""
    ]
    for i, (x, y) in enumerate(((q["arm"], 0), (0, q["arm"]), (-q["arm"], 0), (0, -q["arm"]))):
        parts.append(f"""  <link name="rotor{i}">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.01"/></geometry><material name="rotor{i}_m"><color rgba="0.9 0.2 0.2 0.6"/></material></visual>
  </link>
""")
        parts.append(joint(f"rotor{i}_mount", "fixed", "body", f"rotor{i}", (x, y, 0.03)))
    return "".join(parts)


def write(name: str, body: str) -> None:
    (HERE / f"{name}.urdf").write_text(f'<?xml version="1.0"?>\n<robot name="{name}">\n{body}</robot>\n')


def main() -> None:
    write("car", car_body(0.335))
    write(
        "trailers",
        car_body(0.5) + trailer(1, "chassis", (0, 0, 0), 1.0) + trailer(2, "trailer1", (-1.0, 0, 0), 1.0),
    )
    write("quadrotor", quadrotor())


if __name__ == "__main__":
    main()

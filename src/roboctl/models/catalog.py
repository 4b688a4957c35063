"""What ``roboctl robots`` lists about the built-in robots, known without loading a model.

Loading a model imports Pinocchio and parses its file; listing the robots must not. The
built-in descriptions (:data:`roboctl.models.builtin.BUILTIN_ROBOTS`) take their sources from
here, and a test checks each entry's joint count against the loaded model.
"""

from __future__ import annotations

from typing import NamedTuple


class BuiltinRobot(NamedTuple):
    """One built-in robot as listed.

    Attributes:
        name: The name ``--robot`` takes.
        dof: Actuated joints.
        source: Where its parameters were published.
    """

    name: str
    dof: int
    source: str


BUILTIN_CATALOG: dict[str, BuiltinRobot] = {
    robot.name: robot
    for robot in (
        BuiltinRobot(
            "planar2", 2, "Slotine & Li, IJRR 1987 / Applied Nonlinear Control, Example 9.2"
        ),
        BuiltinRobot(
            "panda", 7, "Gaz et al., RA-L 2019 (identified inertia and friction); libfranka limits"
        ),
        BuiltinRobot(
            "ur5", 6, "Universal Robots ROS 2 description (DH, masses, CoMs); cylinder inertias"
        ),
        BuiltinRobot("iiwa14", 7, "MuJoCo Menagerie / Drake (CAD inertials); KUKA limits"),
    )
}

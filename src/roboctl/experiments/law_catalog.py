"""The registered laws as the command line lists them, known without importing any law.

Importing the laws pulls in Pinocchio, SciPy and python-control; listing them in ``--help``
and validating a scenario's ``controller.name`` must not. The registry
(:data:`roboctl.experiments.registry.CONTROLLERS`) pairs each entry here with its builder, and
refuses to import if the two disagree.
"""

from __future__ import annotations

from typing import NamedTuple

#: Trials iterative learning control runs unless told: enough for its error to fall an order
#: of magnitude on the default moves.
ILC_TRIALS = 5


class LawInfo(NamedTuple):
    """One registered law, as listed.

    Attributes:
        name: Registry name.
        summary: One line on the law.
        task_space: Whether the law tracks a tool reference (a ``TaskReference``) rather than
            joint positions.
        needs_artifact: Whether the law needs a file made beforehand (a trained policy).
        learns: Whether the law learns over repeated trials (its setup runs ``trials`` of
            them; a comparison reports the last and discloses the rehearsal).
        default_trials: Trials a learning law runs when nothing says how many (``run``,
            ``compare`` and ``advise`` alike).
    """

    name: str
    summary: str
    task_space: bool = False
    needs_artifact: bool = False
    learns: bool = False
    default_trials: int = 1


LAWS: dict[str, LawInfo] = {
    law.name: law
    for law in (
        LawInfo("pid", "independent-joint PID with anti-windup"),
        LawInfo("pd_gravity", "PD + gravity compensation"),
        LawInfo("computed_torque", "computed torque (inverse dynamics, one RNEA)"),
        LawInfo("sliding_mode", "sliding mode with a boundary layer"),
        LawInfo("adaptive", "Slotine–Li adaptive computed torque (payload parameters)"),
        LawInfo("hinf", "computed torque + PD inner loop + H∞ mixed-sensitivity outer loop"),
        LawInfo(
            "ilc",
            "iterative learning control: learned feed-forward over PD + gravity (--trials)",
            learns=True,
            default_trials=ILC_TRIALS,
        ),
        LawInfo("mpc", "model predictive control (iLQR, receding horizon)"),
        LawInfo(
            "policy", "a trained RL policy (--policy DIR, from roboctl train)", needs_artifact=True
        ),
        LawInfo("joint_impedance", "joint PD+ impedance"),
        LawInfo(
            "cartesian_impedance",
            "Cartesian spring–damper + gravity, null-space posture (no F/T sensor)",
            task_space=True,
        ),
        LawInfo("impedance", "target impedance with the full model and F/T", task_space=True),
        LawInfo(
            "admittance", "admittance shaper around a stiff Cartesian impedance", task_space=True
        ),
        LawInfo(
            "osc", "operational space (Khatib) with a null-space posture task", task_space=True
        ),
        LawInfo("hybrid", "hybrid force/position (Raibert–Craig)", task_space=True),
    )
}


def task_space_laws() -> tuple[str, ...]:
    """Names of the registered laws that track a tool reference."""
    return tuple(name for name, law in LAWS.items() if law.task_space)

"""Task-space control laws: impedance (with and without force sensing), admittance, hybrid
force/position and operational space control with null-space tasks, each on the full tool
pose or on its position only (:class:`TaskAxes`)."""

from typing import TYPE_CHECKING

from roboctl._lazy import lazy_exports

if TYPE_CHECKING:
    from roboctl.controllers.references import MissingTaskReference
    from roboctl.controllers.task_space.admittance import AdmittanceController
    from roboctl.controllers.task_space.admittance_shaper import AdmittanceGains, AdmittanceShaper
    from roboctl.controllers.task_space.cartesian_impedance import (
        CartesianImpedanceController,
        CartesianImpedanceGains,
        CoriolisCompensation,
    )
    from roboctl.controllers.task_space.hybrid_force_position import (
        HybridForcePositionController,
        HybridGains,
    )
    from roboctl.controllers.task_space.impedance import ImpedanceController, ImpedanceGains
    from roboctl.controllers.task_space.missing_contact_target import MissingContactTarget
    from roboctl.controllers.task_space.operational_space import (
        OperationalSpaceController,
        OperationalSpaceGains,
    )
    from roboctl.controllers.task_space.target_impedance import TargetImpedance
    from roboctl.controllers.task_space.task_axes import TaskAxes, default_task_axes

__all__ = [
    "AdmittanceController",
    "AdmittanceGains",
    "AdmittanceShaper",
    "CartesianImpedanceController",
    "CartesianImpedanceGains",
    "CoriolisCompensation",
    "HybridForcePositionController",
    "HybridGains",
    "ImpedanceController",
    "ImpedanceGains",
    "MissingContactTarget",
    "MissingTaskReference",
    "OperationalSpaceController",
    "OperationalSpaceGains",
    "TargetImpedance",
    "TaskAxes",
    "default_task_axes",
]

lazy_exports(__name__, __file__)

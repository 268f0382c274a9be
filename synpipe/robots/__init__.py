"""Robot kinematics for retargeting: kinematic trees, built-in hands and arms, batched CLIK.

Pure core (arrays in, arrays out); only :mod:`synpipe.robots.models` and
:mod:`synpipe.robots.urdf` read files (the reference files of ``shared/data/real/reference``
that some models are built from, and URDFs).
"""

from synpipe.robots.clik import (
    ArmResult,
    ClikResult,
    ClikStatus,
    RetargetError,
    arm_targets_from_quaternions,
    solve_arm,
    solve_fingertips,
)
from synpipe.robots.models import (
    ROBOT_HANDS,
    CouplingDifference,
    ReferenceDataMissing,
    allegro_hand,
    default_reference_dir,
    graspit_hand,
    kuka_lwr4p,
    schunk_svh,
    shadow_hand,
    svh_coupling_differences,
    ub_hand_iv,
)
from synpipe.robots.tree import (
    Coupling,
    DHChain,
    DHLink,
    KinematicTree,
    OriginJoint,
    RobotModelError,
    Tip,
    coupling_from_mimic,
    rotation_from_rpy,
    transform,
    tree_from_dh,
    tree_from_joint_origins,
)
from synpipe.robots.urdf import UrdfError, UrdfModel, read_urdf

__all__ = [
    "ROBOT_HANDS",
    "ArmResult",
    "ClikResult",
    "ClikStatus",
    "Coupling",
    "CouplingDifference",
    "DHChain",
    "DHLink",
    "KinematicTree",
    "OriginJoint",
    "ReferenceDataMissing",
    "RetargetError",
    "RobotModelError",
    "Tip",
    "UrdfError",
    "UrdfModel",
    "allegro_hand",
    "arm_targets_from_quaternions",
    "coupling_from_mimic",
    "default_reference_dir",
    "graspit_hand",
    "kuka_lwr4p",
    "read_urdf",
    "rotation_from_rpy",
    "schunk_svh",
    "shadow_hand",
    "solve_arm",
    "solve_fingertips",
    "svh_coupling_differences",
    "transform",
    "tree_from_dh",
    "tree_from_joint_origins",
    "ub_hand_iv",
]

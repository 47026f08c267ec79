"""Classical whole-body door-opening pipeline (Maljkovic, ETH 2021): pure-numpy math modules."""

from .angular import misalignment_angle, plan_angular_velocity
from .config import (
    AngularPlannerConfig,
    ClassicalPolicyConfig,
    InitialEstimationConfig,
    JointQPConfig,
    OnlineEstimationConfig,
    RobotLimits,
    SplitterConfig,
    VelocityProfileConfig,
    WallAvoidanceConfig,
)
from .estimation import (
    E0_EE,
    ButterworthFilter,
    InitialDirectionProber,
    OnlineDirectionEstimator,
    ProberOutput,
    butterworth_coefficients,
    candidate_directions,
    initial_direction_from_probes,
    pca_direction,
    projection,
)
from .joint_qp import JointQPProblem, JointQPResult, JointVelocityQP, JointVelocitySLSQP, box_bounds
from .planner import PlannerInput, PlannerOutput, WholeBodyPlanner
from .splitting import (
    FixedBaseSplitter,
    LCQPSplitter,
    QCCOSplitter,
    SOCPSplitter,
    SplitResult,
    VelocitySplitter,
    adaptive_scaling,
    make_splitter,
    mid_range_joint_velocity,
    polygon_constraints,
    qcco_objective,
)
from .velocity_profile import VelocityProfile
from .walls import Constraint, WallConstraints, half_planes

from .classical import ClassicalPolicy, unflatten_observation

__all__ = [
    "AngularPlannerConfig", "ClassicalPolicyConfig", "InitialEstimationConfig", "JointQPConfig",
    "OnlineEstimationConfig", "RobotLimits", "SplitterConfig", "VelocityProfileConfig", "WallAvoidanceConfig",
    "Constraint", "WallConstraints", "half_planes",
    "E0_EE", "ButterworthFilter", "InitialDirectionProber", "OnlineDirectionEstimator", "ProberOutput",
    "butterworth_coefficients", "candidate_directions", "initial_direction_from_probes", "pca_direction",
    "projection", "VelocityProfile", "misalignment_angle", "plan_angular_velocity",
    "FixedBaseSplitter", "LCQPSplitter", "QCCOSplitter", "SOCPSplitter", "SplitResult", "VelocitySplitter",
    "adaptive_scaling", "make_splitter", "mid_range_joint_velocity", "polygon_constraints", "qcco_objective",
    "JointQPProblem", "JointQPResult", "JointVelocityQP", "JointVelocitySLSQP", "box_bounds",
    "PlannerInput", "PlannerOutput", "WholeBodyPlanner", "ClassicalPolicy", "unflatten_observation",
]

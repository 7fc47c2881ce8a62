"""Numerical core of shoulder_ros: the six-muscle glenohumeral model (no ROS imports).

    from shoulder_ros.model import ShoulderModel
    model = ShoulderModel.from_config()            # default anatomy and settings
    r = model.solve(q, qdot, qddot)                # one sample, humerothoracic YXY angles [rad]
    batch = model.solve_batch(t, q)                # a whole motion, rates from rotations
"""

from .anatomy import DELTOID, MUSCLE_NAMES, ROTATOR_CUFF, Anatomy, load_anatomy
from .config import Settings
from .core import Result, ShoulderModel, SolverState, warm_up_presets
from .differentiation import RotationDifferentiator, zero_phase_rates
from .kinematics import ArmState, Rhythm
from .loadsharing import SolveStatus
from .stability import StabilityMonitor, StabilityState
from .validation import AnatomyError, ConfigError

__all__ = [
    "ShoulderModel",
    "warm_up_presets",
    "Result",
    "SolverState",
    "Settings",
    "Anatomy",
    "load_anatomy",
    "ArmState",
    "Rhythm",
    "RotationDifferentiator",
    "zero_phase_rates",
    "SolveStatus",
    "StabilityState",
    "StabilityMonitor",
    "ConfigError",
    "AnatomyError",
    "MUSCLE_NAMES",
    "ROTATOR_CUFF",
    "DELTOID",
]

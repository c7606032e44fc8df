"""ndso: drift-free, limit-respecting acceleration-level motion planning of redundant arms.

Implements the neural-dynamic synchronous-optimization (NDSO) scheme of Zhang, Zhou and Fan
(Frontiers in Neurorobotics, 2018) with its LVI-PDNN solver, exact-QP and pseudo-inverse
baselines, for one arm or several.
"""

from .exceptions import ConfigError, LimitError, NDSOError, PathError, ShapeError, SolverError
from .limits import JointLimits

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "NDSOError",
    "ConfigError",
    "ShapeError",
    "LimitError",
    "PathError",
    "SolverError",
    "JointLimits",
]

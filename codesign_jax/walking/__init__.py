"""MJX walking check: MJCF of a design, batched designs, DCM walking controller, metrics."""

from .. import _mjx  # noqa: F401  (first: MJX without its Warp notice)
from .controller import ControllerConfig as ControllerConfig
from .gait import GaitConfig as GaitConfig
from .metrics import gait_limits as gait_limits
from .metrics import gait_search as gait_search
from .metrics import walk_candidates as walk_candidates
from .mjcf import MjcfOptions as MjcfOptions
from .mjcf import to_xml as to_xml
from .rollout import WalkConfig as WalkConfig

"""Physical-intelligence instance: simulated human-robot collaborative lifting (MJX) and controller-gain search."""

from .. import _mjx  # noqa: F401  (first: MJX without its Warp notice)
from .controller import GAIN_NAMES as GAIN_NAMES
from .controller import Gains as Gains
from .metrics import ObjectiveWeights as ObjectiveWeights
from .metrics import rollout_metrics as rollout_metrics
from .plan import CollabError as CollabError
from .plan import HeightRange as HeightRange
from .plan import human_postures as human_postures
from .plan import plan_endpoints as plan_endpoints
from .run import Prepared as Prepared
from .run import motions as motions
from .run import prepare as prepare
from .run import simulate as simulate
from .sim import SimConfig as SimConfig

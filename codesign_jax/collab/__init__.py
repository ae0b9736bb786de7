"""Physical-intelligence instance: simulated human-robot collaborative lifting (MJX) and controller-gain search."""

from .. import _mjx  # noqa: F401  (first: MJX without its Warp notice)
from .controller import GAIN_NAMES as GAIN_NAMES
from .controller import Gains as Gains
from .designs import collab_design as collab_design
from .metrics import PAPER_TRACKING_MEAN as PAPER_TRACKING_MEAN
from .metrics import rollout_metrics as rollout_metrics
from .motion import Motion as Motion
from .motion import motions as motions
from .plan import CollabError as CollabError
from .plan import HeightRange as HeightRange
from .plan import plan_batch as plan_batch
from .plan import plan_endpoints as plan_endpoints
from .postures import PostureGrid as PostureGrid
from .postures import human_postures as human_postures
from .run import Prepared as Prepared
from .run import prepare as prepare
from .run import simulate as simulate
from .sim import SimConfig as SimConfig

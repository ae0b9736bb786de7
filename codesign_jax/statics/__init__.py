"""Coupled human-robot-load statics: scenes, the N_Lambda torque projection and its fast equivalent, batching."""

from .evaluate import METHODS as METHODS
from .evaluate import evaluate as evaluate
from .result import StaticsResult as StaticsResult
from .scene import Agent as Agent
from .scene import Assembly as Assembly
from .scene import GraspContact as GraspContact
from .scene import GroundContact as GroundContact
from .scene import Scene as Scene
from .scene import SceneError as SceneError
from .scene import assemble as assemble
from .scenes import lifting_scene as lifting_scene
from .torques import TorqueSolution as TorqueSolution
from .torques import fast_torques as fast_torques
from .torques import nlambda_torques as nlambda_torques

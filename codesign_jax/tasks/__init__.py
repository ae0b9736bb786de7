"""Tasks: lifting postures, the ergonomics profile, the hardware problem, and their sweep evaluators."""

from . import evaluators as evaluators  # registers the 'lifting' sweep evaluator
from .ergonomics import ErgonomicsProfile as ErgonomicsProfile
from .ergonomics import ergonomics_profile as ergonomics_profile
from .hardware import evaluate_design as evaluate_design
from .hardware import hardware_task as hardware_task
from .hardware import optimize_hardware as optimize_hardware
from .lifting import LiftingWeights as LiftingWeights
from .lifting import PostureData as PostureData
from .lifting import lifting_task as lifting_task
from .lifting import solve_postures as solve_postures

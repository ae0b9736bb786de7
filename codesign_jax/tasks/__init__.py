"""Tasks: posture problems (lifting, the ergonomics profile, the joint design + postures problem)."""

from .ergonomics import ErgonomicsProfile as ErgonomicsProfile
from .ergonomics import ergonomics_profile as ergonomics_profile
from .hardware import hardware_task as hardware_task
from .lifting import LiftingWeights as LiftingWeights
from .lifting import PostureData as PostureData
from .lifting import lifting_task as lifting_task
from .posture_solve import solve_postures as solve_postures

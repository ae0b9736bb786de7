"""Sensitivity maps: where the robot's design moves the human's back (and the torques) by more than the
posture solver's own noise (``codesign sensitivity``)."""

from .config import SensitivityConfig as SensitivityConfig
from .config import load_sensitivity_config as load_sensitivity_config
from .config import parse_sensitivity as parse_sensitivity
from .run import run_sensitivity as run_sensitivity
from .stats import informative_cells as informative_cells
from .stats import summarize as summarize

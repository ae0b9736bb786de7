"""Built-in models: the default robot, humans and the load."""

from .stickbot import PAPER_DESIGN_GROUPS as PAPER_DESIGN_GROUPS
from .stickbot import PAPER_JOINTS as PAPER_JOINTS
from .stickbot import stickbot as stickbot
from .stickbot import stickbot_design_space as stickbot_design_space

default_robot = stickbot
default_design_space = stickbot_design_space

"""Built-in models: the default robot, humans and the load."""

from .box import box_load as box_load
from .human import PAPER_HUMAN_JOINTS as PAPER_HUMAN_JOINTS
from .human import REFERENCE_SUBJECTS as REFERENCE_SUBJECTS
from .human import generate_human as generate_human
from .human import human_population as human_population
from .human import reference_human as reference_human
from .human import reference_population as reference_population
from .stickbot import PAPER_DESIGN_GROUPS as PAPER_DESIGN_GROUPS
from .stickbot import PAPER_JOINTS as PAPER_JOINTS
from .stickbot import stickbot as stickbot
from .stickbot import stickbot_design_space as stickbot_design_space

default_robot = stickbot
default_design_space = stickbot_design_space

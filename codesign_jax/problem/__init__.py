"""The design problem layer: ``build_problem(config) -> Problem``, ``score(problem, designs) -> Scores``
(arrays (B, H, N, L)) and one ``aggregate(scores, how)``; every consumer scores designs here."""

from .aggregate import Aggregation as Aggregation
from .aggregate import aggregate as aggregate
from .aggregate import reduce as reduce
from .builders import build_humans as build_humans
from .builders import design_space as design_space
from .builders import human_specs as human_specs
from .core import Problem as Problem
from .core import Scores as Scores
from .core import build_problem as build_problem
from .core import make_problem as make_problem
from .core import merge_rows as merge_rows
from .core import nominal_postures as nominal_postures
from .core import posture_task as posture_task
from .core import reference_scores as reference_scores
from .core import score as score
from .core import score_designs as score_designs
from .core import score_traced as score_traced
from .core import warm_starts as warm_starts
from .fixed import as_space_model as as_space_model
from .fixed import score_model as score_model

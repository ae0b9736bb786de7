"""Pure-JAX optimizers: constrained least squares (postures), genetic search, projected Adam."""

from .genetic import GeneticResult as GeneticResult
from .genetic import GeneticSettings as GeneticSettings
from .genetic import genetic_search as genetic_search
from .gradient import AdamSettings as AdamSettings
from .gradient import adam_minimize as adam_minimize
from .least_squares import SolveResult as SolveResult
from .least_squares import SolverSettings as SolverSettings
from .least_squares import best_of as best_of
from .least_squares import lagrangian as lagrangian
from .least_squares import solve as solve

"""Design sweeps: samplers, evaluators, the chunked/sharded/resumable engine and results folders."""

from .engine import SweepSummary as SweepSummary
from .engine import process_chunk_range as process_chunk_range
from .engine import run_sweep as run_sweep
from .evaluators import Evaluator as Evaluator
from .evaluators import make_evaluator as make_evaluator
from .evaluators import register_evaluator as register_evaluator
from .evaluators import registered_kinds as registered_kinds
from .results import ResultsError as ResultsError
from .results import load_results as load_results
from .results import read_metadata as read_metadata
from .results import results_config as results_config
from .results import validate_results as validate_results
from .samplers import Sampler as Sampler

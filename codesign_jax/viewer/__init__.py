"""Web viewer of candidate robots (viser): the selected candidate with the human and the load, in the browser."""

from .app import ViewerApp as ViewerApp
from .app import is_loopback as is_loopback
from .postures import NeutralPostures as NeutralPostures
from .postures import feet_statics as feet_statics
from .results import Results as Results
from .results import ResultsError as ResultsError
from .results import safe_path as safe_path

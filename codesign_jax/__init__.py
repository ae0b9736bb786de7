"""codesign_jax: batch co-design of humanoid robots with the humans they work beside.

The core is re-exported here; tasks, optimizers, walking and the sweep engine
live in their own subpackages.
"""

from ._blas import single_threaded_lapack as _single_threaded_lapack
from .design import DesignGroup as DesignGroup
from .design import DesignSpace as DesignSpace
from .errors import CodesignError as CodesignError
from .errors import DesignError as DesignError
from .errors import ModelError as ModelError
from .errors import URDFError as URDFError
from .model import Model as Model
from .model import Params as Params
from .model import Topology as Topology
from .model import reduce_model as reduce_model
from .model import stack_models as stack_models
from .urdf import read_urdf as read_urdf
from .urdf import write_urdf as write_urdf

__version__ = "0.1.0"

# XLA's CPU LAPACK calls run from several threads at once; a multi-threaded OpenBLAS under
# them can deadlock (codesign_jax._blas).
_single_threaded_lapack()

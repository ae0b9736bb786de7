"""``python -m codesign_jax``: the ``codesign`` command without the console script."""

import sys

from .cli import main

sys.exit(main())

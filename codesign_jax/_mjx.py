"""MuJoCo MJX, imported without its notice about the optional Warp backend.

``import mujoco.mjx`` prints "Failed to import warp: ..." (and the same for
``mujoco_warp``) to stdout when the optional ``warp`` package is absent. MJX's
JAX backend, the one this package uses, does not need Warp, so the line only
alarms. Importing through here drops exactly those lines; anything else the
import prints is passed on.
"""

from __future__ import annotations

import contextlib
import io
import sys

_NOTICES = ("Failed to import warp:", "Failed to import mujoco_warp:")


def _import_quietly():
    if "mujoco.mjx" in sys.modules:
        from mujoco import mjx

        return mjx
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        from mujoco import mjx
    for line in buf.getvalue().splitlines(keepends=True):
        if not line.startswith(_NOTICES):
            sys.stdout.write(line)
    return mjx


mjx = _import_quietly()

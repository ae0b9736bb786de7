"""The device a result was computed on, named for its report and its file name."""

from __future__ import annotations

import os
import platform


def device_name() -> str:
    """Human-readable name of the default JAX device (e.g. 'NVIDIA H100 80GB HBM3' or 'cpu: x86_64 (2 cores)')."""
    import jax

    d = jax.devices()[0]
    if d.platform == "cpu":
        return f"cpu: {platform.processor() or platform.machine()} ({os.cpu_count()} cores)"
    return getattr(d, "device_kind", d.platform)


def device_tag() -> str:
    """The default device as a file-name part: ``cpu`` or its kind, lower case (``nvidia_h100_80gb_hbm3``)."""
    import jax

    d = jax.devices()[0]
    if d.platform == "cpu":
        return "cpu"
    return getattr(d, "device_kind", d.platform).lower().replace(" ", "_").replace("/", "_")


__all__ = ["device_name", "device_tag"]

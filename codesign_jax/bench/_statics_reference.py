"""Pinocchio + numpy N_Lambda loop of the paper's scene, run in a single-thread subprocess by ``bench statics``.

Usage: ``python -m codesign_jax.bench._statics_reference COUNT SEED`` prints one
JSON line {"per_eval_s", "count"}. The BLAS thread variables are set by the
caller before numpy loads, so numpy's pseudo-inverses run on one thread.
"""

from __future__ import annotations

import json
import sys
import time


def main(count: int, seed: int) -> dict:
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from ..statics.reference import PinocchioScene
    from .statics import paper_inputs

    scene, models, _, _, qs = paper_inputs(np.float64, count, seed)
    ps = PinocchioScene(scene, models)
    samples = [{k: np.asarray(v[i]) for k, v in qs.items()} for i in range(count)]
    ps.solve(samples[0])  # warm-up
    t0 = time.perf_counter()
    for q in samples:
        ps.solve(q)
    return {"per_eval_s": (time.perf_counter() - t0) / count, "count": count}


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]), int(sys.argv[2]))))

"""Every committed results page equals its re-rendering from the committed JSON (codesign_jax.reports)."""

from __future__ import annotations

import difflib
import json

import numpy as np
import pytest

from codesign_jax import reports
from codesign_jax.reports import REPORTS, ROOT


@pytest.mark.parametrize("page", sorted(REPORTS))
def test_committed_page_equals_its_rendering(page):
    report = REPORTS[page]
    for src in report.sources:
        assert (ROOT / src).is_file(), f"{page}: source {src} is not committed"
    committed = (ROOT / page).read_text()
    text = report.render()
    diff = "".join(difflib.unified_diff(committed.splitlines(True), text.splitlines(True), page, "rendered", n=1))
    assert text == committed, f"{page} differs from its rendering ({reports._cmd(page)} rewrites it):\n{diff}"
    assert "python -m codesign_jax.reports" in text or "Reproduce: `" in text  # the command is beside the table


def test_every_committed_results_readme_is_registered():
    """A results README or report page that nobody renders is a page that can drift."""
    pages = {str(p.relative_to(ROOT)) for p in (ROOT / "results").rglob("*.md")}
    # Pages of other folders join the registry when their renderers land.
    pending = {"results/bench/README.md", "results/ergonomics/README.md"}
    assert pages - pending <= set(REPORTS), sorted(pages - pending - set(REPORTS))


def test_walking_json_limits_are_gait_limits_of_its_grid():
    from codesign_jax.walking.metrics import gait_limits

    d = json.loads((ROOT / "results/walking/original_vs_C.json").read_text())
    lim = gait_limits(d["walks"], d["lengths"], d["durations"])
    for key, value in lim.items():
        np.testing.assert_array_equal(np.asarray(d[key], float), value, err_msg=key)


def test_gait_limits_definition():
    from codesign_jax.walking.metrics import first_run_limit, gait_limits

    T = np.array([1.0, 0.8, 0.6, 0.5, 0.4])
    assert first_run_limit(np.array([0, 1, 1, 0, 1], bool), T) == 0.6
    assert first_run_limit(np.array([1, 1, 1, 1, 1], bool), T) == 0.4
    assert np.isnan(first_run_limit(np.zeros(5, bool), T))
    walks = np.zeros((1, 2, 5), bool)
    walks[0, 0] = [0, 1, 1, 0, 1]
    walks[0, 1] = [1, 0, 0, 0, 0]
    lim = gait_limits(walks, [0.1, 0.2], T)
    np.testing.assert_array_equal(lim["min_step_duration"], [[0.6, 1.0]])
    np.testing.assert_array_equal(lim["max_step_length"], [[0.2, 0.1, 0.1, np.nan, 0.1]])
    assert lim["longest_step"][0] == 0.2
    with pytest.raises(ValueError, match="durations decrease"):
        gait_limits(walks, [0.1, 0.2], T[::-1])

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
    # the command that reproduces the page is printed beside its tables
    assert any(c in text for c in ("python -m codesign_jax.reports", "Reproduce: `", "`codesign ")), page


@pytest.mark.parametrize("key", sorted(reports.FRAGMENTS), ids=lambda k: f"{k[0]}:{k[1]}")
def test_committed_fragment_equals_its_rendering(key):
    """A generated passage of a hand-written page (the README's limitations) equals its rendering."""
    frag = reports.FRAGMENTS[key]
    for src in frag.sources:
        assert (ROOT / src).is_file(), f"{key}: source {src} is not committed"
    committed = (ROOT / frag.page).read_text()
    assert reports.splice(committed, frag.name, frag.render()) == committed, (
        f"{frag.page}: passage '{frag.name}' differs from its rendering (python -m codesign_jax.reports {frag.page})"
    )


def test_splice_replaces_only_between_its_markers():
    begin, end = reports.markers("x")
    text = f"a\n{begin}\nold\n{end}\nb\n"
    assert reports.splice(text, "x", "\nnew\n") == f"a\n{begin}\nnew\n{end}\nb\n"
    with pytest.raises(KeyError, match="fragment 'y'"):
        reports.splice(text, "y", "")
    with pytest.raises(KeyError, match="once each"):
        reports.splice(text + begin, "x", "")


def test_every_committed_results_readme_is_registered():
    """A results README or report page that nobody renders is a page that can drift."""
    pages = {str(p.relative_to(ROOT)) for p in (ROOT / "results").rglob("*.md")}
    index = set(reports.INDEX_PAGES)
    assert pages - index <= set(REPORTS), sorted(pages - index - set(REPORTS))


@pytest.mark.parametrize("page", reports.INDEX_PAGES)
def test_index_pages_carry_no_results_table(page):
    """An index page names folders and commands; a table of figures belongs in a rendered page."""
    rows = [line for line in (ROOT / page).read_text().splitlines() if line.lstrip().startswith("|")]
    assert not rows, f"{page} has table rows; render them from JSON instead: {rows[:3]}"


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

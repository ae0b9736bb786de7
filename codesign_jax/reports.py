"""Committed results pages rendered from their committed JSON: one registry, one command to re-render them.

``python -m codesign_jax.reports`` rewrites every registered page; ``--check`` only
compares (exit 1 on a difference); a path argument picks pages. The test suite
re-renders every page and fails on any difference, so a table cannot drift from
its data. A results folder adds its page with :func:`register_report`.
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class Report:
    """A page (path relative to the repository root) and ``render() -> str`` from its sources."""

    page: str
    sources: tuple[str, ...]
    render: Callable[[], str]


REPORTS: dict[str, Report] = {}


@dataclasses.dataclass(frozen=True)
class Fragment:
    """A generated passage of a hand-written page: the text between its two markers (:func:`splice`)."""

    page: str
    name: str
    sources: tuple[str, ...]
    render: Callable[[], str]


FRAGMENTS: dict[tuple[str, str], Fragment] = {}


def markers(name: str) -> tuple[str, str]:
    """The begin and end markers of fragment ``name`` (HTML comments: invisible on the rendered page)."""
    return f"<!-- generated: {name} ({_cmd('README.md')}) -->", f"<!-- end generated: {name} -->"


def splice(text: str, name: str, body: str) -> str:
    """``text`` with the passage between fragment ``name``'s markers replaced by ``body``.

    Raises:
        KeyError: the markers are not in ``text`` (in this order, once each).
    """
    begin, end = markers(name)
    a, b = text.find(begin), text.find(end)
    if a < 0 or b < a or text.count(begin) != 1 or text.count(end) != 1:
        raise KeyError(f"fragment '{name}': markers {begin!r} ... {end!r} not found once each, in order")
    return text[: a + len(begin)] + body + text[b:]


def register_fragment(page: str, name: str, sources: tuple[str, ...], target: str, *args, **kwargs) -> None:
    """Register the passage ``name`` of ``page``, rendered like a page (:func:`register_report`)."""
    mod, fn = target.split(":")

    def render() -> str:
        return getattr(importlib.import_module(mod), fn)(*args, **kwargs)

    FRAGMENTS[page, name] = Fragment(page, name, tuple(sources), render)


def register_report(page: str, sources: tuple[str, ...], target: str, *args, **kwargs) -> None:
    """Register ``page`` rendered by ``target`` ("module:function", imported when rendered) called
    with ``args``/``kwargs`` (source paths are relative to the repository root and resolved)."""
    mod, fn = target.split(":")

    def render() -> str:
        f = getattr(importlib.import_module(mod), fn)

        def resolve(v):
            return str(ROOT / v) if isinstance(v, str) and v in sources else v

        return f(*(resolve(a) for a in args), **{k: resolve(v) for k, v in kwargs.items()})

    REPORTS[page] = Report(page, tuple(sources), render)


def _cmd(page: str) -> str:
    return f"python -m codesign_jax.reports {page}"


register_report(
    "results/walking/README.md",
    ("results/walking/original_vs_C.json",),
    "codesign_jax.walking.report:render_file",
    "results/walking/original_vs_C.json",
)
register_report(
    "results/hardware/README.md",
    ("results/hardware/paper_problem.json",),
    "codesign_jax.paper_pages:markdown_file",
    "results/hardware/paper_problem.json",
)


def _register_hardware_efforts() -> None:
    """The effort runs of the paper's hardware problems (each folder's README and the comparison page)."""
    folder = ROOT / "results/hardware"
    found = [*folder.glob("*/*/paper_problem.json"), *folder.glob("default_budget/*/*/paper_problem.json")]
    runs = sorted(str(p.relative_to(ROOT)) for p in found)
    for src in runs:
        register_report(
            src.replace("paper_problem.json", "README.md"), (src,), "codesign_jax.paper_pages:markdown_file", src
        )
    register_report(
        "results/hardware/efforts.md",
        tuple(runs),
        "codesign_jax.paper_report:effort_comparison",
        root=str(ROOT / "results/hardware"),
    )


_register_hardware_efforts()

register_report(
    "results/hardware/claim.md",
    tuple(sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "results/hardware").rglob("paper_problem.json"))),
    "codesign_jax.paper_claim:claim_page",
    str(ROOT / "results/hardware"),
)


def claim_limitation() -> str:
    """The README's limitation line on the paper's claim (results/hardware/claim.md)."""
    from .paper_claim import claim_sentence

    text = claim_sentence(ROOT / "results/hardware")
    return "\n* The paper's hardware claim, tested: " + text[0].lower() + text[1:] + "\n"


register_fragment(
    "README.md", "paper-claim", REPORTS["results/hardware/claim.md"].sources, "codesign_jax.reports:claim_limitation"
)


def _register_collab() -> None:
    """Every collaboration run under results/collab: its README.md beside its collab.json."""
    for src in sorted((ROOT / "results/collab").glob("**/collab.json")):
        rel = str(src.relative_to(ROOT))
        page = rel.replace("collab.json", "README.md")
        register_report(page, (rel,), "codesign_jax.collab.report:render_file", rel, _cmd(page))


_register_collab()


# ---- pages whose renderers read a whole folder ------------------------------------------
def ergonomics_comparison() -> str:
    """``results/ergonomics/comparison.md`` from the profiles committed beside it."""
    from .tasks.ergonomics_report import comparison_page

    return comparison_page(ROOT / "results/ergonomics", shown="results/ergonomics")


def bench_readme() -> str:
    """``results/bench/README.md`` from the benchmark JSON files committed beside it."""
    from .bench.report import render as render_bench

    return render_bench(ROOT / "results/bench")


register_report(
    "results/ergonomics/comparison.md",
    tuple(sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "results/ergonomics").glob("*/*/profile.json"))),
    "codesign_jax.reports:ergonomics_comparison",
)
register_report(
    "results/bench/README.md",
    tuple(sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "results/bench").glob("*.json"))),
    "codesign_jax.reports:bench_readme",
)


def sensitivity_page() -> str:
    """``results/sensitivity/README.md`` from the maps committed beside it (each ``*/summary.json``)."""
    from .sensitivity.report import page

    return page(ROOT / "results/sensitivity")


register_report(
    "results/sensitivity/README.md",
    tuple(sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "results/sensitivity").glob("*/summary.json"))),
    "codesign_jax.reports:sensitivity_page",
)


def informative_page() -> str:
    """``results/sensitivity/informative/README.md`` from the maps and the informative problem's result."""
    from .sensitivity.informative_report import page

    return page(ROOT / "results/sensitivity")


register_report(
    "results/sensitivity/informative/README.md",
    REPORTS["results/sensitivity/README.md"].sources
    + tuple(p.relative_to(ROOT).as_posix() for p in (ROOT / "results/sensitivity/informative").glob("result.json")),
    "codesign_jax.reports:informative_page",
)

#: Index pages: prose that names folders and commands, with no figure or table of results
#: (the test checks that they carry no table).
INDEX_PAGES = ("results/ergonomics/README.md",)


def render(page: str) -> str:
    """The rendered text of a registered page."""
    if page not in REPORTS:
        raise KeyError(f"no report registered for '{page}' (registered: {', '.join(sorted(REPORTS))})")
    return REPORTS[page].render()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    check = "--check" in argv
    given = [a for a in argv if a != "--check"]
    pages = [p for p in given if p in REPORTS] if given else sorted(REPORTS)
    unknown = [p for p in given if p not in REPORTS and not any(p == page for page, _ in FRAGMENTS)]
    for page in unknown:
        render(page)  # raises KeyError naming the registered pages
    stale = []
    for page in pages:
        text = render(page)
        path = ROOT / page
        if path.exists() and path.read_text() == text:
            continue
        stale.append(page)
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    for (page, name), frag in FRAGMENTS.items():
        if given and page not in given:
            continue
        path = ROOT / page
        old = path.read_text()
        text = splice(old, name, frag.render())
        if text != old:
            stale.append(f"{page} ({name})")
            if not check:
                path.write_text(text)
    for page in stale:
        print(f"{'stale' if check else 'rewrote'}: {page}")
    return 1 if check and stale else 0


if __name__ == "__main__":
    raise SystemExit(main())

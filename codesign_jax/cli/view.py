"""``codesign view RESULTS``: open a results folder's candidates in the browser (viser)."""

from __future__ import annotations

import argparse

from ._common import add_reference_dir, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="look at the candidates of a results folder in the browser",
        description="Start a web viewer of a results folder (results/<name>) and print its URL. "
        "It binds 127.0.0.1 unless --host names another interface.",
    )
    p.add_argument("results", help="results folder holding candidates.parquet and metadata.json")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="interface to bind (default 127.0.0.1; 0.0.0.0 exposes the viewer to the network)",
    )
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if taken)")
    p.add_argument(
        "--top", type=positive_int, default=50, help="candidates listed in the picker after filtering (default 50)"
    )
    add_reference_dir(p, "the reference subjects of the sweep's humans.subjects, as the sweep read them")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from ..errors import ConfigError, DesignError
    from ..reference import activate
    from ..robots import stickbot_design_space
    from ..viewer import ViewerApp
    from ..viewer.postures import humans_from_config
    from ..viewer.results import Results

    # The designs of the folder are checked like a --design value, before the viewer builds anything.
    space = stickbot_design_space()
    results = Results(args.results, space.names, space.default)
    try:
        space.validate(results.designs, check_bounds=False)
    except DesignError as e:
        raise ConfigError(f"{args.results}: {e}") from None
    activate(args.reference_dir)
    humans = humans_from_config(results.config, args.reference_dir)
    print("humans: " + "; ".join(h.label for h in humans), flush=True)
    if not results.has_heights:
        print(f"load heights: the paper's {list(results.heights)} m (the sweep has none)", flush=True)
    app = ViewerApp(args.results, host=args.host, port=args.port, top_n=args.top, humans=humans)
    app.start()
    print("press Ctrl+C to stop", flush=True)
    try:
        while True:
            time.sleep(1.0)
    finally:
        app.stop()

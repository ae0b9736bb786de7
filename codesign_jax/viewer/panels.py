"""The viewer's GUI: candidate picker with objective filters, scene options, details, exports, walking playback."""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from ..columns import column_label
from ..errors import CodesignError
from .scene import legend_html

# The panels drive a ViewerApp (codesign_jax.viewer.app), which imports this module: typed as
# Any here so that the two modules do not import each other.
ViewerApp = Any

MAX_FILTERS = 8  # objective sliders shown (the first objectives of the table)
NO_MATCH = "(no candidate matches the filters)"


def _fmt(v: Any) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.4g}"


class Panels:
    """GUI handles of a :class:`~codesign_jax.viewer.app.ViewerApp` and their callbacks."""

    def __init__(self, app: ViewerApp) -> None:
        self.app = app
        gui = app.server.gui
        res = app.results
        self.labels: dict[str, int] = {}
        self.filters: dict[str, Any] = {}
        with gui.add_folder("Candidates"):
            self.count = gui.add_markdown("")
            self.top = gui.add_number("Show top N", app.top_n, min=1, max=1000, step=1)
            for c in res.objectives[:MAX_FILTERS]:
                v = res.table[c].to_numpy(float)
                v = v[np.isfinite(v)]
                if v.size == 0 or v.min() == v.max():
                    continue
                lo, hi = float(v.min()), float(v.max())
                step = (hi - lo) / 200
                is_max = c in res.maximize
                label = f"{'min' if is_max else 'max'} {column_label(c)}"
                self.filters[c] = gui.add_slider(
                    label,
                    lo,
                    hi + step,
                    step,
                    lo if is_max else hi + step,
                    hint=f"keep candidates with {column_label(c)} {'>=' if is_max else '<='} this value",
                )
                self.filters[c].on_update(lambda _: self.apply_filters())
            self.top.on_update(lambda _: self.apply_filters())
            self.picker = gui.add_dropdown(
                "Candidate", self._options(), hint="ordered by Pareto rank, ties by normalized objective sum"
            )
            self.picker.on_update(lambda _: self._pick())
        with gui.add_folder("Scene"):
            self.height = gui.add_dropdown(
                "Load height" if app.results.has_heights else "Load height (paper's)",
                [f"{h:.2f} m" for h in app.heights],
                hint=None if app.results.has_heights else "the sweep has no load heights: the paper's are shown",
            )
            self.height.on_update(
                lambda _: app.set_height(app.heights[[f"{h:.2f} m" for h in app.heights].index(self.height.value)])
            )
            human_labels = [h.label for h in app.humans]
            self.human = gui.add_dropdown("Human", human_labels)
            self.human.on_update(lambda _: app.set_human(human_labels.index(self.human.value)))
            self.ghost = gui.add_checkbox("Original design (ghost)", True)
            self.torque = gui.add_checkbox("Torque colours", True)
            self.markers = gui.add_checkbox("CoM and support polygon", True)
            self.wrenches = gui.add_checkbox("Foot wrenches", True)
            for cb in (self.ghost, self.torque, self.markers, self.wrenches):
                cb.on_update(lambda _: app.refresh())
            self.posture_note = gui.add_markdown("")
            self.legend = gui.add_html("")
        with gui.add_folder("Candidate details"):
            self.details = gui.add_markdown("")
        with gui.add_folder("Export", expand_by_default=False):
            self.urdf = gui.add_button("Export URDF", hint="writes into the results folder's exports/")
            self.mjcf = gui.add_button("Export MJCF", hint="writes into the results folder's exports/")
            self.export_note = gui.add_markdown("")
            self.urdf.on_click(lambda _: self._export("urdf"))
            self.mjcf.on_click(lambda _: self._export("mjcf"))
        self.walking = None
        if app.rollouts:
            self._walking_panel()

    # ---- state read by the app ------------------------------------------------------------
    @property
    def options(self) -> dict[str, bool]:
        return {
            "ghost": self.ghost.value,
            "torque": self.torque.value,
            "markers": self.markers.value,
            "wrenches": self.wrenches.value,
        }

    def on_scene_changed(self) -> None:
        app, res = self.app, self.app.results
        post = app.postures
        solved = bool(post.get("solved", False))
        note = post.get("label") or ("solved postures" if solved else "postures not solved")
        self.posture_note.content = f"**Postures** ({app.provider_name}): {note}"
        self.legend.content = legend_html(app.vmax) if self.torque.value and app.vmax > 0 else ""
        row = res.table.iloc[app.row]
        rank = app.ranks[list(app.rows).index(app.row)] if app.row in app.rows else float("nan")
        lines = [
            f"**Candidate {int(row['candidate']) if 'candidate' in res.table.columns else app.row}** (row {app.row}, Pareto rank {_fmt(rank)})",
            "",
            "| parameter | value |",
            "|---|---|",
        ]
        lines += [f"| {n} | {_fmt(v)} |" for n, v in zip(app.design_space.names, res.designs[app.row])]
        lines += ["", "| metric | value |", "|---|---|"]
        lines += [f"| {c} | {_fmt(row[c])} |" for c in res.table.columns if c not in app.design_space.names]
        self.details.content = "\n".join(lines)

    # ---- candidates --------------------------------------------------------------------------
    def _label(self, row: int, rank: float) -> str:
        res = self.app.results
        first = res.objectives[0] if res.objectives else None
        extra = f" | {first} {_fmt(res.table[first].iloc[row])}" if first else ""
        ident = res.table["candidate"].iloc[row] if "candidate" in res.table.columns else row
        return f"#{ident} | rank {_fmt(rank)}{extra}"

    def _options(self) -> list[str]:
        self.labels = {self._label(int(r), float(k)): int(r) for r, k in zip(self.app.rows, self.app.ranks)}
        total = len(self.app.results)
        self.count.content = f"{len(self.labels)} listed of {total} candidates"
        return list(self.labels) or [NO_MATCH]

    def apply_filters(self) -> None:
        res = self.app.results
        upper = {c: s.value for c, s in self.filters.items() if c not in res.maximize}
        lower = {c: s.value for c, s in self.filters.items() if c in res.maximize}
        self.app.filter(upper, lower, int(self.top.value))
        options = self._options()
        self.picker.options = options  # resets the value (and the scene) when the shown candidate drops out

    def _pick(self) -> None:
        row = self.labels.get(self.picker.value)
        if row is not None and row != self.app.row:
            self.app.select(row)

    # ---- exports -----------------------------------------------------------------------------
    def _export(self, kind: str) -> None:
        try:
            path = self.app.export(kind)
        except CodesignError as e:
            self.export_note.content = f"export failed: {e}"
            return
        self.export_note.content = f"wrote `{path.relative_to(self.app.root)}` in the results folder"

    # ---- walking playback --------------------------------------------------------------------
    def _walking_panel(self) -> None:
        app, gui = self.app, self.app.server.gui
        with gui.add_folder("Walking rollouts", expand_by_default=False):
            self.walking = gui.add_dropdown("Rollout", app.rollouts)
            self.show_walk = gui.add_checkbox("Show rollout (hides the lift)", False)
            self.frame = gui.add_slider("Frame", 0, 1, 1, 0)
            self.play = gui.add_checkbox("Play", False)
            self.walk_note = gui.add_markdown("")
        self.walking.on_update(lambda _: self._load_walk())
        self.show_walk.on_update(lambda _: self._toggle_walk())
        self.frame.on_update(lambda _: self._walk_frame())
        self._load_walk()
        threading.Thread(target=self._player, daemon=True).start()

    def _load_walk(self) -> None:
        try:
            r = self.app.load_walking(self.walking.value)
        except CodesignError as e:
            self.walk_note.content = f"cannot play: {e}"
            return
        self.frame.max = max(r.num_frames - 1, 1)
        self.frame.value = 0
        self.walk_note.content = f"{r.num_frames} frames, {r.t[-1] - r.t[0]:.2f} s"
        self._walk_frame()

    def _toggle_walk(self) -> None:
        show = self.show_walk.value
        for key, nodes in self.app.nodes.items():
            nodes.visible = (key == "walking") if show else (key != "walking" and (key != "ghost" or self.ghost.value))
        for m in self.app.markers.values():
            m.visible = not show and self.markers.value
        self._walk_frame()

    def _walk_frame(self) -> None:
        if self.show_walk.value:
            self.app.show_walking_frame(int(self.frame.value))

    def _player(self) -> None:
        """Advance the frame slider in (roughly) real time while Play is checked."""
        while not self.app._stop_play.is_set():
            r = self.app.rollout
            if self.play.value and self.show_walk.value and r is not None and r.num_frames > 1:
                dt = float(np.median(np.diff(r.t))) if r.num_frames > 1 else 0.01
                step = max(1, int(round(0.05 / max(dt, 1e-6))))
                self.frame.value = (int(self.frame.value) + step) % r.num_frames
                time.sleep(0.05)
            else:
                time.sleep(0.1)


def build_panels(app: ViewerApp) -> Panels:
    return Panels(app)

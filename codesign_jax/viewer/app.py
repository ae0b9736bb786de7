"""The viewer application: a viser server showing one selected candidate of a results folder.

Only the selected candidate's scene exists at any time (robot, its original
design as a ghost, the human, the load and the markers), so a table of any
number of candidates costs one scene; the picker lists the best ``top_n``
candidates after filtering.
"""

from __future__ import annotations

import ipaddress
import sys
import threading
import warnings
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from ..design import DesignSpace
from ..errors import CodesignError
from ..model import Model
from ..precision import precise_jit
from .playback import Rollout, find_rollouts, load_rollout
from .postures import HUMAN, ROBOT, HumanChoice, Provider, humans_from_config, torque_vector
from .results import Results, ResultsError, safe_path
from .scene import GREY, AgentMarkers, ModelNodes, colormap, kinematics, link_torques
from .solved import default_provider

LOOPBACK = ("localhost",)
AGENT_COLORS = {"robot": (225, 225, 230), "human": (235, 200, 170), "box": (170, 120, 70)}
EXPORTS = "exports"


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback addresses (127.0.0.0/8, ::1)."""
    if host in LOOPBACK:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class ViewerApp:
    """A viser web viewer of the candidates of one results folder.

    Args:
        results_dir: the results folder (``results/<name>``).
        host: interface to bind; loopback by default. Any other interface
            exposes the viewer to the network and prints a warning on start.
        port: TCP port (0 picks a free one; a taken port moves to the next free one).
        provider: posture provider (see :mod:`codesign_jax.viewer.postures`);
            default: the lifting posture solver when available, else neutral postures.
        top_n: how many candidates the picker lists after filtering.
        design_space: the design space of the table's design columns (default: the stickbot's).
        humans: the human selector's entries (default: the sweep's, :func:`humans_from_config`).
        reference_dir: where the sweep's reference subjects are read from (default: the usual search).

    Raises:
        ResultsError: the folder does not exist or is not a results folder.
        CodesignError: a bad host or port.
    """

    def __init__(
        self,
        results_dir: str | Path,
        host: str = "127.0.0.1",
        port: int = 8080,
        provider: Provider | None = None,
        *,
        top_n: int = 50,
        design_space: DesignSpace | None = None,
        humans: list[HumanChoice] | None = None,
        reference_dir=None,
    ) -> None:
        from ..robots import stickbot_design_space

        if not isinstance(host, str) or not host.strip():
            raise CodesignError(f"host must be a non-empty string, got {host!r}")
        if isinstance(port, bool) or not isinstance(port, (int, np.integer)) or not 0 <= int(port) <= 65535:
            raise CodesignError(f"port must be an integer in [0, 65535], got {port!r}")
        if int(top_n) < 1:
            raise CodesignError(f"top_n must be at least 1, got {top_n!r}")
        self.design_space = design_space or stickbot_design_space()
        self.results = Results(results_dir, self.design_space.names, self.design_space.default)
        self.root = self.results.root
        self.host, self.port, self.top_n = host, int(port), int(top_n)
        # The lifting problem of the sweep, as the posture solver builds it (humans, heights).
        self.config, sweep_humans = humans_from_config(self.results.config, reference_dir)
        self.humans = humans or sweep_humans
        self.provider, self.provider_name = (
            (provider, getattr(provider, "__name__", type(provider).__name__))
            if provider
            else default_provider(self.config, self.humans, reference_dir)
        )
        if hasattr(self.provider, "on_ready"):  # a background provider: redraw when a solve ends
            self.provider.on_ready = self.refresh
        self.heights = self.config.task.heights
        self.height, self.human_index = self.heights[0], 0
        self.rows, self.ranks = self.results.ranked(np.arange(len(self.results)), self.top_n)
        self.row: int = int(self.rows[0])
        self.postures: dict[str, Any] = {}
        self.nodes: dict[str, ModelNodes] = {}
        self.markers: dict[str, AgentMarkers] = {}
        self.rollouts = find_rollouts(self.root)
        self.rollout: Rollout | None = None
        self.server: Any = None
        self._lock = threading.RLock()
        self._apply = precise_jit(self.design_space.apply_model)
        self._original: Model | None = None
        self.stopping = threading.Event()  # set by stop(): the playback thread ends

    # ---- lifecycle -------------------------------------------------------------------
    @property
    def url(self) -> str:
        if self.server is None:
            raise CodesignError("the viewer is not started")
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
        shown = f"[{shown}]" if ":" in shown else shown
        return f"http://{shown}:{self.server.get_port()}"

    def start(self, verbose: bool = True) -> str:
        """Start the server, build the GUI and the first candidate's scene; return the URL."""
        import viser

        from .panels import build_panels

        if not is_loopback(self.host):
            msg = f"the viewer binds {self.host}: anyone who can reach this machine on port {self.port} can use it"
            warnings.warn(msg, stacklevel=2)
            print(f"warning: {msg}", file=sys.stderr)
        self.server = viser.ViserServer(
            host=self.host, port=self.port, label=f"codesign: {self.results.name}", verbose=False
        )
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = (2.4, -2.6, 1.9)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.75)
        self.server.scene.add_grid("/ground", width=4.0, height=4.0, cell_size=0.25, section_size=1.0)
        self.gui = build_panels(self)
        self.refresh()
        if verbose:
            print(f"codesign view: {len(self.results)} candidates of '{self.results.name}' at {self.url}", flush=True)
        return self.url

    def stop(self) -> None:
        """Stop the playback thread and the server."""
        self.stopping.set()
        if hasattr(self.provider, "close"):
            self.provider.close()
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> ViewerApp:
        self.start(verbose=False)
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # ---- models ------------------------------------------------------------------------
    def robot_model(self, design: np.ndarray) -> Model:
        """The design's robot model (design parameters applied to the nominal model)."""
        return self._apply(jnp.asarray(design, dtype=self.design_space.model.params.mass.dtype))

    @property
    def original_model(self) -> Model:
        if self._original is None:
            self._original = self.robot_model(self.design_space.default)
        return self._original

    # ---- selection ---------------------------------------------------------------------
    def filter(
        self, upper: dict[str, float] | None = None, lower: dict[str, float] | None = None, top_n: int | None = None
    ) -> list[int]:
        """Re-rank the candidates within the objective bounds; returns the listed rows, best first."""
        with self._lock:
            if top_n is not None:
                self.top_n = max(1, int(top_n))
            rows = self.results.filter_rows(upper, lower)
            self.rows, self.ranks = self.results.ranked(rows, self.top_n)
            return [int(r) for r in self.rows]

    def select(self, row: int) -> None:
        """Show candidate ``row`` (a row of the candidates table)."""
        if not 0 <= int(row) < len(self.results):
            raise CodesignError(f"candidate row {row} is outside the table (0..{len(self.results) - 1})")
        with self._lock:
            self.row = int(row)
            self.refresh()

    def set_height(self, height: float) -> None:
        with self._lock:
            self.height = float(height)
            self.refresh()

    def set_human(self, index: int) -> None:
        if not 0 <= int(index) < len(self.humans):
            raise CodesignError(f"human {index} does not exist (0..{len(self.humans) - 1})")
        with self._lock:
            self.human_index = int(index)
            self.refresh()

    # ---- scene -------------------------------------------------------------------------
    def _nodes(self, key: str, model: Model, color, opacity=None) -> ModelNodes:
        nodes = self.nodes.get(key)
        if nodes is None or nodes.topology != model.topology:
            if nodes is not None:
                nodes.remove()
            nodes = self.nodes[key] = ModelNodes(self.server.scene, f"/{key}", model, color=color, opacity=opacity)
        else:
            nodes.set_model(model)
        return nodes

    def refresh(self) -> None:
        """Rebuild the current candidate's postures and update the scene in place."""
        if self.server is None:
            return
        with self._lock, self.server.atomic():
            design = self.results.designs[self.row]
            post = self.provider(design, self.height, self.human_index)
            self.postures = post
            models = dict(post.get("models") or {})
            models.setdefault("robot", self.robot_model(design))
            if "box" not in models:
                from ..robots.box import box_load

                models["box"] = box_load()
            options = self.gui.options if getattr(self, "gui", None) else {}
            torques = {
                a: torque_vector(models[a], (post.get("torques") or {}).get(a))
                for a in ("robot", "human")
                if a in models
            }
            finite = [np.abs(t[np.isfinite(t)]) for t in torques.values() if t is not None]
            vmax = float(max((x.max() for x in finite if x.size), default=0.0))
            self.vmax = vmax
            show_torque = options.get("torque", True)
            kins = {}
            for agent in ("robot", "human", "box"):
                if agent not in models or agent not in post:
                    if agent in self.nodes:
                        self.nodes[agent].visible = False
                    continue
                kin = kins[agent] = kinematics(models[agent], post[agent])
                nodes = self._nodes(agent, models[agent], AGENT_COLORS[agent])
                nodes.set_pose(kin)
                nodes.visible = True
                tau = torques.get(agent)
                if show_torque and tau is not None and vmax > 0:
                    nodes.set_colors(colormap(link_torques(models[agent].topology, tau), vmax))
                else:
                    nodes.set_colors(AGENT_COLORS[agent])
            if "robot" in kins:
                self._ghost(models["robot"], post["robot"], kins["robot"], options.get("ghost", True))
            for spec in (ROBOT, HUMAN):
                if spec.name not in kins:
                    continue
                markers = self.markers.get(spec.name) or self.markers.setdefault(
                    spec.name, AgentMarkers(self.server.scene, f"/markers/{spec.name}", spec.color)
                )
                wrenches = (post.get("foot_wrenches") or {}).get(spec.name) if options.get("wrenches", True) else None
                markers.update(models[spec.name], post[spec.name], spec.foot_links, wrenches)
                markers.visible = options.get("markers", True)
            if getattr(self, "gui", None):
                self.gui.on_scene_changed()

    def _ghost(self, robot: Model, q: np.ndarray, kin, show: bool) -> None:
        """The original design at the candidate's joint angles, soles lowered or raised to the candidate's."""
        original = self.original_model
        qg = np.array(q, dtype=float)
        kin_o = kinematics(original, qg)
        soles = [robot.topology.link_index(s) for s in ROBOT.soles]
        qg[2] += kin.p[soles, 2].min() - kin_o.p[soles, 2].min()
        nodes = self._nodes("ghost", original, GREY, opacity=0.25)
        nodes.set_pose(kinematics(original, qg))
        nodes.visible = show

    # ---- exports -----------------------------------------------------------------------
    def export(self, kind: str) -> Path:
        """Write the selected candidate's URDF (``kind="urdf"``) or MJCF (``"mjcf"``) into ``exports/``."""
        if kind not in ("urdf", "mjcf"):
            raise CodesignError(f"unknown export kind '{kind}' (urdf, mjcf)")
        folder = safe_path(self.root, EXPORTS)
        folder.mkdir(exist_ok=True)
        folder = safe_path(self.root, EXPORTS)  # again: the folder may have been a symlink
        name = f"{self.results.name}_candidate_{self.row}".replace("/", "_")
        path = safe_path(self.root, EXPORTS, f"{name}.{'urdf' if kind == 'urdf' else 'xml'}")
        model = self.robot_model(self.results.designs[self.row])
        if kind == "urdf":
            from ..urdf import write_urdf

            write_urdf(model, path)
        else:
            try:
                from ..walking.mjcf import to_xml
            except ImportError as e:
                raise CodesignError(f"MJCF export needs codesign_jax.walking.mjcf ({e})") from None
            to_xml(model, path=path)
        return path

    # ---- walking playback ----------------------------------------------------------------
    def load_walking(self, name: str) -> Rollout:
        """Load ``walking/<name>`` (a rollout of the selected candidate unless it names its design)."""
        with self._lock:
            self.rollout = load_rollout(self.root, name, self.design_space.model.topology.nq)
            if self.rollout.design is not None and self.rollout.design.shape != (self.design_space.size,):
                bad = self.rollout
                self.rollout = None
                raise ResultsError(
                    f"walking rollout '{name}': design vector of length {bad.design.shape[0]}, expected {self.design_space.size}"
                )
            return self.rollout

    def show_walking_frame(self, frame: int) -> None:
        """Show frame ``frame`` of the loaded rollout under ``/walking``."""
        if self.rollout is None or self.server is None:
            return
        with self._lock, self.server.atomic():
            r = self.rollout
            design = (
                r.design
                if r.design is not None
                else self.results.designs[
                    r.candidate if r.candidate is not None and 0 <= r.candidate < len(self.results) else self.row
                ]
            )
            model = self.robot_model(design)
            nodes = self._nodes("walking", model, AGENT_COLORS["robot"])
            nodes.set_pose(kinematics(model, r.q[int(np.clip(frame, 0, r.num_frames - 1))]))

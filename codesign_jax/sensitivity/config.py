"""Configuration of a sensitivity map: a lifting sweep configuration plus a ``[sensitivity]`` table.

The sweep tables say what one design is scored on, exactly as for ``codesign sweep``:
``[design]`` (the multipliers and their bounds), ``[sampler]`` (the designs of the map,
``sobol`` by default), ``[humans]``, ``[task]`` (heights, load masses, weights; ``kind =
"lifting"``), ``[solver]`` and ``[run]`` (output folder, seed, precision, and
``chunk_size``: rows per compiled call). ``[sensitivity]`` adds the axes of the map::

    [sensitivity]
    efforts = ["torque", "strength", "discomfort"]   # human effort models, one map each
    seeds = 3             # independent restart sets of each noise design (>= 2)
    noise_designs = 8     # designs scored at every seed set, the original design first

``task.effort`` is replaced by each of ``efforts`` in turn.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from pathlib import Path
from typing import Any

from ..config import EFFORT_MODELS, SweepConfig, parse_config
from ..errors import ConfigError

DEFAULTS = {"efforts": list(EFFORT_MODELS), "seeds": 3, "noise_designs": 8}


@dataclasses.dataclass(frozen=True)
class SensitivityConfig:
    """A sensitivity map's configuration (:func:`load_sensitivity_config`).

    Attributes:
        sweep: the lifting problem every design is scored on (its ``task.effort`` unused).
        efforts: human effort models, one map each.
        seeds: independent restart sets (salts ``0 .. seeds - 1``) of each noise design.
        noise_designs: how many designs (the original first, then the first Sobol designs)
            are scored at every seed set; the others at seed set 0 only.
    """

    sweep: SweepConfig
    efforts: tuple[str, ...]
    seeds: int
    noise_designs: int

    @property
    def designs(self) -> int:
        """Designs of the map: the original and ``sampler.n`` sampled ones."""
        return self.sweep.sampler.n + 1

    def for_effort(self, effort: str) -> SweepConfig:
        """The sweep configuration of one effort model's map."""
        return dataclasses.replace(self.sweep, task=dataclasses.replace(self.sweep.task, effort=effort))

    def to_dict(self) -> dict[str, Any]:
        out = self.sweep.to_dict()
        out["task"].pop("effort", None)
        out["sensitivity"] = {"efforts": list(self.efforts), "seeds": self.seeds, "noise_designs": self.noise_designs}
        return out

    def hash(self) -> str:
        """Stable hash of everything that changes the rows (output folder, name and chunk size left out)."""
        d = self.to_dict()
        d["run"] = {k: v for k, v in d["run"].items() if k not in ("name", "output", "chunk_size")}
        return hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]

    @property
    def output_dir(self) -> Path:
        return self.sweep.output_dir


def parse_sensitivity(data: dict[str, Any], *, text: str | None = None, source: str | None = None):
    """A :class:`SensitivityConfig` from a nested dict (as read from TOML)."""
    data = dict(data)
    raw = data.pop("sensitivity", {})
    where = f"{source}: " if source else ""
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}sensitivity: must be a table, got {raw!r}")
    unknown = set(raw) - set(DEFAULTS)
    if unknown:
        raise ConfigError(f"{where}sensitivity: unknown keys {sorted(unknown)} (known: {', '.join(DEFAULTS)})")
    sweep = parse_config(data, text=text, source=source)
    if sweep.task.kind != "lifting":
        raise ConfigError(f"{where}task.kind: a sensitivity map scores lifting postures (kind = 'lifting')")
    if "effort" in data.get("task", {}):
        raise ConfigError(f"{where}task.effort: a sensitivity map takes its effort models from sensitivity.efforts")
    efforts = raw.get("efforts", DEFAULTS["efforts"])
    if not isinstance(efforts, list) or not efforts or any(e not in EFFORT_MODELS for e in efforts):
        raise ConfigError(
            f"{where}sensitivity.efforts: a non-empty list of {', '.join(EFFORT_MODELS)}, got {efforts!r}"
        )
    if len(set(efforts)) != len(efforts):
        raise ConfigError(f"{where}sensitivity.efforts: lists an effort model twice: {efforts}")
    ints = {}
    for key, least in (("seeds", 2), ("noise_designs", 1)):
        v = raw.get(key, DEFAULTS[key])
        if isinstance(v, bool) or not isinstance(v, int) or v < least:
            raise ConfigError(f"{where}sensitivity.{key}: an integer >= {least}, got {v!r}")
        ints[key] = v
    cfg = SensitivityConfig(sweep, tuple(efforts), ints["seeds"], ints["noise_designs"])
    if cfg.noise_designs > cfg.designs:
        raise ConfigError(
            f"{where}sensitivity.noise_designs: {cfg.noise_designs} is more than the map's {cfg.designs} designs "
            f"(the original and sampler.n = {sweep.sampler.n})"
        )
    return cfg


def load_sensitivity_config(path: str | Path) -> SensitivityConfig:
    """Read a sensitivity configuration file (errors name the key, and the line where known)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the configuration: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    return parse_sensitivity(data, text=text, source=str(path))


__all__ = ["DEFAULTS", "SensitivityConfig", "load_sensitivity_config", "parse_sensitivity"]

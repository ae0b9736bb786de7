"""TOML table reader of the sweep configuration: key paths, type checks, unknown keys, line numbers."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

from .errors import ConfigError

_REQUIRED = object()


def _line_of(text: str | None, path: str) -> int | None:
    """Best-effort line number of a key path in TOML text (the table header, or the key under it)."""
    if not text:
        return None
    # "humans.subjects[2]" is on the line of the key "subjects": the index is not part of the key.
    parts = re.sub(r"\[\d+\]", "", path).split(".")
    lines = text.splitlines()
    if len(parts) == 1:  # a top-level table
        header = re.compile(r"^\s*\[\s*" + re.escape(parts[0]) + r"\s*\]\s*(#.*)?$")
        return next((i + 1 for i, line in enumerate(lines) if header.match(line)), None)
    for depth in range(len(parts) - 1, 0, -1):
        header = re.compile(r"^\s*\[\s*" + r"\s*\.\s*".join(map(re.escape, parts[:depth])) + r"\s*\]\s*(#.*)?$")
        for i, line in enumerate(lines):
            if header.match(line):
                key = re.compile(r"^\s*" + re.escape(parts[depth]) + r"\s*=")
                for j in range(i + 1, len(lines)):
                    if lines[j].lstrip().startswith("["):
                        break
                    if key.match(lines[j]):
                        return j + 1
                return i + 1
    return None


def _close(word: str, choices) -> str | None:
    """The choice a misspelt ``word`` most likely meant, if any is close."""
    import difflib

    hits = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.75)
    return hits[0] if hits else None


class _Reader:
    """Reads one table, tracking its key path; ``finish`` rejects keys nobody asked for."""

    def __init__(self, data: Any, path: str, ctx: _Context) -> None:
        self.path, self.ctx = path, ctx
        if not isinstance(data, Mapping):
            ctx.fail(path, f"must be a table, got {type(data).__name__}")
        self.data, self.used = dict(data), set()

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def has(self, k: str) -> bool:
        return k in self.data

    def get(self, k: str, kind: str, default: Any = _REQUIRED) -> Any:
        self.used.add(k)
        if k not in self.data:
            if default is _REQUIRED:
                self.ctx.fail(self.key(k), "missing (required)")
            return default
        return self.ctx.check(self.key(k), self.data[k], kind)

    def table(self, k: str, required: bool = False) -> _Reader:
        self.used.add(k)
        if k not in self.data and required:
            near = _close(k, [x for x in self.data if x not in self.used])
            hint = f"; '{near}' is there: did you mean [{self.key(k)}]?" if near else ""
            path = self.key(near) if near else self.key(k)
            self.ctx.fail(path, f"missing table [{self.key(k)}] (required){hint}")
        return _Reader(self.data.get(k, {}), self.key(k), self.ctx)

    def finish(self, allowed_hint: str = "") -> None:
        extra = [k for k in self.data if k not in self.used]
        if extra:
            known = ", ".join(sorted(self.used))
            near = _close(extra[0], sorted(self.used))
            mean = f"did you mean '{near}'? " if near else ""
            self.ctx.fail(
                self.key(extra[0]), f"unknown key '{extra[0]}' ({mean}known keys here: {known}){allowed_hint}"
            )


class _Context:
    def __init__(self, text: str | None, source: str | None) -> None:
        self.text, self.source = text, source

    def fail(self, path: str, message: str):
        line = _line_of(self.text, path)
        where = f"{self.source}: " if self.source else ""
        at = f" (line {line})" if line else ""
        raise ConfigError(f"{where}{path}: {message}{at}")

    def check(self, path: str, value: Any, kind: str) -> Any:
        def number(v) -> bool:
            return isinstance(v, int | float) and not isinstance(v, bool)

        ok = {
            "int": isinstance(value, int) and not isinstance(value, bool),
            "float": number(value),
            "str": isinstance(value, str),
            "bool": isinstance(value, bool),
            "floats": isinstance(value, list) and all(number(v) for v in value),
            "strs": isinstance(value, list) and all(isinstance(v, str) for v in value),
            "pair": isinstance(value, list) and len(value) == 2 and all(number(v) for v in value),
            "any": True,
        }[kind]
        if not ok:
            expect = {
                "floats": "a list of numbers",
                "strs": "a list of strings",
                "pair": "a [low, high] pair of numbers",
            }.get(kind, f"a {kind}")
            self.fail(path, f"must be {expect}, got {value!r}")
        # TOML reads nan and inf as floats; no key of a configuration means them.
        if kind == "float" and not math.isfinite(value):
            self.fail(path, f"must be a finite number, got {value!r}")
        if kind in ("floats", "pair"):
            for i, v in enumerate(value):
                if not math.isfinite(v):
                    self.fail(f"{path}[{i}]", f"must be a finite number, got {v!r} (in {value!r})")
        if kind == "float":
            return float(value)
        if kind in ("floats", "pair"):
            return tuple(float(v) for v in value)
        if kind == "strs":
            return tuple(value)
        return value

    def choice(self, path: str, value: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            self.fail(path, f"must be one of {', '.join(choices)}, got '{value}'")
        return value

    def bounds(self, path: str, pair: tuple[float, float]) -> tuple[float, float]:
        lo, hi = pair
        if not (lo > 0 and hi > 0):
            self.fail(path, f"bounds must be positive, got [{lo}, {hi}]")
        if lo > hi:
            self.fail(path, f"low {lo} > high {hi}")
        return (lo, hi)

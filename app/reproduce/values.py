"""Numbers out of a results file: paths into its JSON, and how a number is written on a page.

A path is dot-separated: a dict key, a list index, `*` (every key or element, for table rows), or
a filter `[k=v,…]` that picks the one list element whose fields match (numbers compare as
numbers: `table[method=tlqr,eps=0.1].median_ratio`). `A/B` divides two paths' values. A format is
a Python format spec (`.2f`, `.4g`), optionally scaled: `.1f*1e3` writes seconds as milliseconds.
None (a non-finite value, nulled by the strict writer) is written as an em dash, booleans as
yes/no, a list of two as an interval `[lo, hi]` (a table column says which lists are intervals).

A reference names an experiment, a path into its `result` and a format: `EXP:PATH:FMT`. Pages
and the README carry them, in the claims table as `{EXP:PATH:FMT}` and in prose as the marker
`<!-- r:EXP:PATH:FMT -->4.28<!-- /r -->`, so that `tpfc reproduce --check` can re-read them.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

MISSING = "—"
_TOKEN = re.compile(r"\[[^\]]*\]|[^.\[]+")


class PathError(LookupError):
    """A path that does not lead to a value of the results file."""


def _segments(path: str) -> list[str]:
    return _TOKEN.findall(path)


def _matches(value: object, want: str) -> bool:
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            return float(want) == float(value)
        except ValueError:
            return False
    return str(value) == want


def _step(obj: Any, segment: str) -> Any:
    if segment.startswith("["):
        if not isinstance(obj, list):
            raise PathError(f"filter {segment} on a {type(obj).__name__}")
        pairs = [p.split("=", 1) for p in segment[1:-1].split(",")]
        hits = [o for o in obj if isinstance(o, Mapping) and all(_matches(o.get(k), v) for k, v in pairs)]
        if len(hits) != 1:
            raise PathError(f"filter {segment} matches {len(hits)} elements, not one")
        return hits[0]
    if isinstance(obj, Mapping):
        if segment not in obj:
            raise PathError(f"no key {segment!r}")
        return obj[segment]
    if isinstance(obj, list) and segment.lstrip("-").isdigit():
        try:
            return obj[int(segment)]
        except IndexError:
            raise PathError(f"no element {segment}") from None
    raise PathError(f"cannot take {segment!r} of a {type(obj).__name__}")


def lookup(obj: Any, path: str) -> Any:
    """The value at `path` (`A/B`: their quotient; None when either is None)."""
    if "/" in path:
        top, bottom = (lookup(obj, p) for p in path.split("/", 1))
        return None if top is None or bottom in (None, 0) else top / bottom
    for segment in _segments(path):
        obj = _step(obj, segment)
    return obj


def rows(obj: Any, path: str) -> Iterator[tuple[tuple[str, ...], Any]]:
    """Every value `path` reaches, its `*` wildcards expanded, with the keys they took."""

    def walk(o: Any, rest: list[str], labels: tuple[str, ...]) -> Iterator[tuple[tuple[str, ...], Any]]:
        if not rest:
            yield labels, o
            return
        head, tail = rest[0], rest[1:]
        if head != "*":
            yield from walk(_step(o, head), tail, labels)
        elif isinstance(o, Mapping):
            for key, value in o.items():
                yield from walk(value, tail, (*labels, str(key)))
        elif isinstance(o, list):
            for i, value in enumerate(o):
                yield from walk(value, tail, (*labels, str(i)))
        else:
            raise PathError(f"* over a {type(o).__name__}")

    return walk(obj, _segments(path), ())


def number(value: Any, spec: str = ".6g", interval: bool = True) -> str:
    """One value as a page writes it (see the module docstring); with `interval` false a list of
    two is a list like any other (`200, 198`), not `[lo, hi]`."""
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, list):
        if len(value) == 2 and interval:
            return f"[{number(value[0], spec)}, {number(value[1], spec)}]"
        return ", ".join(number(v, spec) for v in value)
    if isinstance(value, int | float):
        fmt, _, scale = spec.partition("*")
        scaled = value * float(scale) if scale else value
        return f"{scaled:{fmt}}" if fmt else str(scaled)
    return str(value)


@dataclass(frozen=True)
class Reference:
    """`EXP:PATH:FMT`: a number of one experiment's result."""

    experiment: str
    path: str
    spec: str

    @classmethod
    def parse(cls, text: str) -> Reference:
        parts = text.split(":")
        if len(parts) != 3 or not parts[0] or not parts[1]:
            raise ValueError(f"reference {text!r} is not EXP:PATH:FMT")
        return cls(*parts)

    def __str__(self) -> str:
        return f"{self.experiment}:{self.path}:{self.spec}"

    def render(self, results: Mapping[str, Mapping[str, Any]]) -> str:
        """The number as written, from the experiments' results files (`result` of each)."""
        if self.experiment not in results:
            return MISSING
        return number(lookup(results[self.experiment]["result"], self.path), self.spec)

"""Numbers quoted in hand-written pages, each tagged with the result it comes from.

README.md and the pages under docs/ quote results in prose; each such number is written inside a
marker naming its experiment, its path in the result and its format (`values.Reference`):

    <!-- r:fingerprint-quadrotor:slopes.tpfc-active.slope:.2f -->4.28<!-- /r -->

The marker is invisible on the rendered page. `tpfc reproduce` rewrites the number in every
marker of an experiment it has just measured (and `--render` in all of them), and `--check`
reports each one that disagrees with its results file; a marker of an experiment not measured
yet is reported as unchecked, not as wrong. A marker right after a backtick (inside inline code)
documents the syntax and is not read.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tpfc.app.reproduce.render import write_text
from tpfc.app.reproduce.values import PathError, Reference

MARKER = re.compile(r"(?<!`)<!-- r:(\S+) -->(.*?)<!-- /r -->")
Results = Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class Problem:
    """A number (or a page) that disagrees with its data, or cannot be checked against it."""

    page: Path
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: {self.message}"


class PendingError(LookupError):
    """The marker's experiment has no results file yet."""


def tagged_pages(docs: Path) -> list[Path]:
    """The hand-written pages: the README beside docs/, and every page under docs/ but the results'."""
    readme = docs.parent / "README.md"
    results = docs / "results"
    pages = sorted(p for p in docs.rglob("*.md") if not p.is_relative_to(results))
    return ([readme] if readme.is_file() else []) + pages


def value_of(text: str, results: Results) -> str:
    """The number a marker's reference stands for; ValueError for a marker that is wrong in
    itself, `PendingError` when its experiment is not measured."""
    ref = Reference.parse(text)
    if ref.experiment not in results:
        raise PendingError(f"{ref.experiment} is not measured yet")
    try:
        return ref.render(results)
    except PathError as err:
        raise ValueError(f"{ref}: not in {ref.experiment}.json ({err})") from err


def check_markers(pages: list[Path], results: Results) -> tuple[list[Problem], list[Problem]]:
    """The tagged numbers that disagree with their results files, and those not checkable yet."""
    problems, pending = [], []
    for page in pages:
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for m in MARKER.finditer(line):
                text, shown = m.groups()
                try:
                    want = value_of(text, results)
                except PendingError as err:
                    pending.append(Problem(page, n, f"{shown} is unchecked: {err}"))
                    continue
                except ValueError as err:
                    problems.append(Problem(page, n, str(err)))
                    continue
                source = f"{text.split(':')[0]}.json"
                if shown != want:
                    problems.append(
                        Problem(page, n, f"the page says {shown} where {source} gives {want} ({text})")
                    )
    return problems, pending


def update_markers(pages: list[Path], results: Results) -> list[Path]:
    """Write each tagged number afresh from the results files; the pages that changed."""

    def fresh(m: re.Match[str]) -> str:
        try:
            return f"<!-- r:{m.group(1)} -->{value_of(m.group(1), results)}<!-- /r -->"
        except (PendingError, ValueError):
            return m.group(0)  # left for --check to report

    changed = []
    for page in pages:
        text = page.read_text()
        new = MARKER.sub(fresh, text)
        if new != text:
            write_text(page, new)
            changed.append(page)
    return changed

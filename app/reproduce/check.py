"""`tpfc reproduce --check`: every published number agrees with the data it came from.

Two kinds of page carry numbers. The results pages are re-rendered from their results files and
compared line by line with what is committed: a hand edit of a table, a results file updated
without its page, a page gone missing. Hand-written pages (README.md and every other page under
docs/) tag each number they quote from a result with a marker,

    <!-- r:fingerprint-quadrotor:slopes.tpfc-active.slope:.2f -->4.28<!-- /r -->

(experiment, path into its result, format: `values.Reference`), and the check writes the tagged
number afresh from the results file and compares. A marker written inside inline code (right
after a backtick) documents the syntax and is not read. Each problem names the page, the line and
the number.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from itertools import zip_longest
from pathlib import Path
from typing import Any

from tpfc.app.reproduce.records import Experiment
from tpfc.app.reproduce.render import INDEX, load_results, rendered
from tpfc.app.reproduce.values import PathError, Reference

MARKER = re.compile(r"(?<!`)<!-- r:(\S+) -->(.*?)<!-- /r -->")
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[+-]?\d+)?")


@dataclass(frozen=True)
class Problem:
    """A number (or a page) that disagrees with its data."""

    page: Path
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: {self.message}"


def _difference(page: Path, have: str, want: str, source: str) -> Problem:
    """The first line where the committed page and its rendering differ, and the number there."""
    pairs = zip_longest(have.splitlines(), want.splitlines(), fillvalue="")
    for n, (a, b) in enumerate(pairs, 1):
        if a == b:
            continue
        for x, y in zip_longest(NUMBER.findall(a), NUMBER.findall(b)):
            if x != y and x is not None and y is not None:
                return Problem(page, n, f"the page says {x} where its data ({source}) give {y}")
            if x != y:
                break
        return Problem(page, n, f"the page reads {a!r} where its data ({source}) render {b!r}")
    return Problem(page, 0, f"differs from what {source} renders")  # only line endings differ


def check_pages(folder: Path, experiments: Mapping[str, Experiment]) -> list[Problem]:
    """Each results page against its rendering, and each figure a page shows."""
    problems = []
    for path, text in rendered(folder, experiments).items():
        source = "the results files" if path.name == INDEX else f"{path.stem}.json"
        if not path.is_file():
            problems.append(Problem(path, 0, "missing: `tpfc reproduce --render` writes it"))
        elif (committed := path.read_text()) != text:
            problems.append(_difference(path, committed, text, source))
    for name, record in load_results(folder, experiments).items():
        problems += [
            Problem(folder / f"{name}.md", 0, f"shows {f['file']}, which is missing")
            for f in record.get("figures", [])
            if not (folder / f["file"]).is_file()
        ]
    known = {f"{name}.json" for name in experiments}
    problems += [
        Problem(p, 0, "a results file of no registered experiment")
        for p in sorted(folder.glob("*.json"))
        if p.name not in known
    ]
    return problems


def _markers(path: Path) -> Iterator[tuple[int, str, str]]:
    for n, line in enumerate(path.read_text().splitlines(), 1):
        for m in MARKER.finditer(line):
            yield n, m.group(1), m.group(2)


def check_markers(files: list[Path], results: Mapping[str, Mapping[str, Any]]) -> list[Problem]:
    """Every tagged number of these pages against its results file."""
    problems = []
    for path in files:
        for n, text, shown in _markers(path):
            try:
                ref = Reference.parse(text)
            except ValueError as err:
                problems.append(Problem(path, n, str(err)))
                continue
            if ref.experiment not in results:
                problems.append(Problem(path, n, f"{ref}: there is no {ref.experiment}.json"))
                continue
            try:
                want = ref.render(results)
            except PathError as err:
                problems.append(Problem(path, n, f"{ref}: not in {ref.experiment}.json ({err})"))
                continue
            if shown != want:
                problems.append(
                    Problem(
                        path, n, f"the page says {shown} where {ref.experiment}.json gives {want} ({ref})"
                    )
                )
    return problems


def tagged_pages(docs: Path) -> list[Path]:
    """The hand-written pages: the README beside docs/, and every page under docs/ but the results'."""
    readme = docs.parent / "README.md"
    pages = [readme] if readme.is_file() else []
    results = docs / "results"
    return pages + sorted(p for p in docs.rglob("*.md") if not p.is_relative_to(results))


def check(docs: Path, experiments: Mapping[str, Experiment]) -> list[Problem]:
    """Every problem of the results pages under `docs/results` and of the tagged numbers."""
    folder = docs / "results"
    results = load_results(folder, experiments)
    return check_pages(folder, experiments) + check_markers(tagged_pages(docs), results)

"""What an experiment is: its commands, its expected time, and how its page shows the result.

An experiment is data, not code: adding one is one `Experiment` record in `experiments.py`. Its
commands are the ones a user would type (`tpfc …` or a benchmark script), with `{out}` for the
run's folder and `{json}` for the file the command writes its JSON to; its tables and figures
are declared here and drawn by `render.py` from the results file alone, so a page can always be
regenerated, and checked, from the data.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """One command of an experiment.

    Attributes
    ----------
    argv
        The arguments after `tpfc` (or after the script), `{out}` and `{json}` substituted.
    script
        A benchmark script relative to the checkout (`benchmarks/soak.py`); None: the `tpfc` CLI.
    key
        The key of this command's JSON in the experiment's `result` when it has several commands.
    omit
        Paths of the tool's JSON left out of the results file (trajectories, raw samples): the
        results files are summaries, committed to the repository.
    """

    argv: tuple[str, ...]
    script: str | None = None
    key: str | None = None
    omit: tuple[str, ...] = ()

    def shown(self, out: str, json: str) -> list[str]:
        """The command line as a user types it, with the run's paths."""
        head = ["tpfc"] if self.script is None else ["python", self.script]
        return head + [a.replace("{out}", out).replace("{json}", json) for a in self.argv]


@dataclass(frozen=True)
class Column:
    """One column of a results table.

    Attributes
    ----------
    header
        The column's heading (with `each`: a format string of the element, `ε = {}`).
    key
        The value's path in the row (`values.lookup`); `$0`, `$1`: the keys the row's `*`
        wildcards took; a path starting `/` is read from the result's top, with `$0`… substituted.
    fmt
        Its format (`values.number`).
    ci
        The path of a `[lo, hi]` interval written after the value.
    each
        The path of a list in the row: one column per element, headed `header.format(element)`,
        holding element i of the list at `key`.
    """

    header: str
    key: str
    fmt: str = ".6g"
    ci: str | None = None
    each: str | None = None


def label(header: str) -> Column:
    """The column of a row's key (the first `*` of `Table.rows`)."""
    return Column(header, "$0", "")


@dataclass(frozen=True)
class Table:
    """A table of the result: one row per value `rows` reaches (`*` wildcards expand)."""

    rows: str
    columns: tuple[Column, ...]
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    """A PNG the commands write into the run's folder, copied beside the page."""

    file: str  # relative to the run's folder
    caption: str


@dataclass(frozen=True)
class Experiment:
    """A published result and the one command that regenerates it.

    Attributes
    ----------
    name
        The page's name (`docs/results/NAME.md`) and `tpfc reproduce NAME`'s.
    title
        The page's heading.
    commands
        What it runs, in order.
    minutes
        Expected wall time on 2 cores.
    summary
        What it measures and how to read it: the page's first paragraph.
    tables, figures
        What the page shows.
    note
        How it departs from the command the published result was first measured with, and why.
    """

    name: str
    title: str
    commands: tuple[Command, ...]
    minutes: float
    summary: str
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()
    note: str = ""

    def json_name(self, command: Command) -> str:
        """The file a command writes its JSON to, in the run's folder."""
        return f"{command.key or self.name}.json"

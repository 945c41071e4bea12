"""Where a result was measured: the checkout, its commit, the machine and the package versions.

The results pages live in the repository (`docs/results/`), not in the installed package, so
`tpfc reproduce` needs the checkout: in the editable install the package's root directory is the
repository's root (pyproject maps `tpfc` to it). Outside a checkout it refuses, unless given
`--docs DIR`; the commit is then unknown and recorded as such.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import tpfc

PACKAGES = (
    "tpfc-sim",
    "numpy",
    "scipy",
    "casadi",
    "pybullet",
    "pymavlink",
    "trimesh",
    "pydantic",
    "matplotlib",
    "gymnasium",
)
RESULTS = Path("docs") / "results"  # the results pages, relative to the checkout
DOCUMENTATION = ("docs", "README.md")  # what a run may write, and no code reads


def checkout() -> Path | None:
    """The repository root the package runs from, or None when it is not a git checkout."""
    root = Path(tpfc.__file__).resolve().parent
    return root if (root / ".git").exists() and (root / "pyproject.toml").is_file() else None


def results_dir(docs: Path | None) -> Path:
    """`DOCS/results`, the checkout's `docs/results` by default; a ValueError outside a checkout."""
    if docs is not None:
        return docs / "results"
    root = checkout()
    if root is None:
        raise ValueError(
            "the results pages live in the repository's docs/: run from a git checkout of T-PFC Sim "
            "(pip install -e .) or give --docs DIR"
        )
    return root / RESULTS


@dataclass(frozen=True)
class Commit:
    """`git rev-parse HEAD`, and whether the tree had uncommitted changes outside the documentation."""

    sha: str | None
    dirty: bool | None

    def as_json(self) -> dict[str, object]:
        return {"sha": self.sha, "dirty": self.dirty}


def _git(root: Path, *args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=root, capture_output=True, text=True, check=True, timeout=60
    ).stdout.strip()


def commit(root: Path | None) -> Commit:
    """The commit the code runs from, and whether the code differs from it: the documentation
    (docs/ and README.md) does not count, since a run itself writes the results pages and the
    numbers tagged in the README."""
    if root is None:
        return Commit(None, None)
    try:
        sha = _git(root, "rev-parse", "HEAD")
        changes = _git(root, "status", "--porcelain", "--", ".", *(f":(exclude){p}" for p in DOCUMENTATION))
    except (OSError, subprocess.SubprocessError):
        return Commit(None, None)
    return Commit(sha, bool(changes))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def machine() -> dict[str, object]:
    """The CPU, cores, OS, Python and package versions, and the load when the run started."""
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "python": sys.version.split()[0],
        "packages": {p: _version(p) for p in PACKAGES},
        "load_average": [round(v, 2) for v in os.getloadavg()],
    }

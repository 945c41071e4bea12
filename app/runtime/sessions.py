"""Files of a session, numbered so that no session ever overwrites another's.

PX4 and ArduPilot number their logs (ArduPilot's 00000001.BIN, …); so does the simulator. Each
`tpfc sim` claims the next free log name in its folder (`vehicle.tlog` in a fresh folder, then
`vehicle-001.tlog`, `vehicle-002.tlog`, …, each with its `.rejected.jsonl` beside it) and each
episode record the next number after every record there (`episode-000.json`, …), so a restart on
the same folder adds files and never truncates one. A name is claimed by creating the file
exclusively, so two processes sharing a folder cannot take the same one.
"""

from __future__ import annotations

import re
from pathlib import Path


def _number(name: str, stem: str, suffix: str) -> int | None:
    """The number in `stem-NNN<suffix>` (0 for the plain `stem<suffix>`), None for other names."""
    if name == stem + suffix:
        return 0
    match = re.fullmatch(re.escape(stem) + r"-(\d+)" + re.escape(suffix), name)
    return int(match[1]) if match else None


def numbered(folder: Path, stem: str, suffix: str, n: int, plain_first: bool) -> Path:
    """The name of number n: `stem-NNN<suffix>`, or `stem<suffix>` for 0 if `plain_first`."""
    return folder / (f"{stem}{suffix}" if plain_first and n == 0 else f"{stem}-{n:03d}{suffix}")


def highest(folder: Path, stem: str, suffixes: tuple[str, ...]) -> int | None:
    """The highest number taken by any of the `stem` files with these suffixes, None if none is."""
    if not folder.is_dir():
        return None
    taken = [n for p in folder.iterdir() for s in suffixes if (n := _number(p.name, stem, s)) is not None]
    return max(taken, default=None)


def claim(folder: Path, stem: str, suffixes: tuple[str, ...] = (".json",), plain_first: bool = False) -> Path:
    """Create (empty) and return the file numbered after every `stem` file with these suffixes;
    the first suffix is the file's, the others are its companions' (which share the number)."""
    folder.mkdir(parents=True, exist_ok=True)
    top = highest(folder, stem, suffixes)
    n = 0 if top is None else top + 1
    while True:
        path = numbered(folder, stem, suffixes[0], n, plain_first)
        try:
            path.open("x").close()
            return path
        except FileExistsError:  # another process took it meanwhile
            n += 1


def claim_beside(path: Path) -> Path:
    """`path` if it does not exist yet, else the next free `STEM-NNN.SUFFIX` beside it (a file the
    user named, such as `--tlog F`, is numbered on rather than overwritten)."""
    suffix = "".join(path.suffixes[-1:])
    return claim(path.parent, path.name[: len(path.name) - len(suffix)], (suffix,), plain_first=True)


def newest(folder: Path, stem: str, suffix: str, plain_first: bool = True) -> Path | None:
    """The highest-numbered `stem` file there is (a session's latest log), None if there is none."""
    top = highest(folder, stem, (suffix,))
    return None if top is None else numbered(folder, stem, suffix, top, plain_first)

"""The distribution installs one import name, `tpfc`, over the repository's top-level folders."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from tests.helpers import python

ROOT = Path(__file__).resolve().parents[1]
TOP = ("app", "controllers", "physics", "assets")


def test_every_package_folder_is_listed_in_pyproject() -> None:
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {"tpfc"} | {
        "tpfc." + ".".join(init.parent.relative_to(ROOT).parts)
        for top in TOP
        for init in (ROOT / top).rglob("__init__.py")
    }
    assert listed == found


def test_tpfc_imports_and_the_generic_names_do_not(tmp_path: Path) -> None:
    code = (
        "import importlib.util as u, sys, tpfc, tpfc.app.cli, tpfc.controllers.gains, tpfc.physics.plant; "
        "print(tpfc.__file__); "
        "print([n for n in ('app', 'controllers', 'physics', 'assets') if u.find_spec(n) is not None]); "
        "print('casadi' in sys.modules)"
    )
    run = python(code, tmp_path)
    assert run.returncode == 0, run.stderr
    out = run.stdout.splitlines()
    assert Path(out[0]).resolve() == ROOT / "__init__.py"
    assert out[1] == "[]"  # outside the checkout, `import app` finds nothing of this project
    assert out[2] == "True"  # the sub-packages really loaded (gains import casadi)


def test_the_api_loads_lazily(tmp_path: Path) -> None:
    """`import tpfc` stays light: `tpfc control` imports it before it prints its port."""
    code = (
        "import sys, tpfc; assert not {'casadi', 'pybullet'} & set(sys.modules), sorted(sys.modules); "
        "tpfc.load_scenario; print('ok')"
    )
    out = python(code, tmp_path, 60)
    assert out.stdout.strip() == "ok", out.stderr


@pytest.mark.slow
def test_the_wheel_holds_tpfc_only(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(ROOT)],
        check=True,
        timeout=600,
    )
    (wheel,) = tmp_path.glob("tpfc_sim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"tpfc"}
    assert "tpfc/assets/scenarios/car.toml" in names and "tpfc/app/cli/__init__.py" in names
    assert not any(n.startswith("tpfc/tests/") for n in names)

"""MkDocs hooks of the documentation site (mkdocs.yml `hooks:`).

* The command and scenario pages hold markers that are replaced, at build time, by what
  `tpfc.app.cli.reference` renders from the argument parser and `tpfc.app.domain.schema_doc`
  from the scenario schema, so those references cannot drift from the code.
* Equations (pymdownx.arithmatex, generic mode) become MathML at build time, which browsers render
  natively: the site loads no script or font from anywhere else.
* The MAVLink page's parameter table is rendered from the vehicle's own parameter table, and the
  architecture page's package layout, like the development page's lists of test files and
  benchmarks, from the modules' own docstrings.
* mkdocstrings finds modules by their folder's name, and this repository's root is the `tpfc`
  package: a temporary folder with a `tpfc` link to the root is put on the search path.
"""

from __future__ import annotations

import ast
import html
import re
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from latex2mathml.converter import convert

from tpfc.app.cli import build_parser, reference
from tpfc.app.domain import schema_doc

ROOT = Path(__file__).resolve().parent.parent
_INLINE = re.compile(r'<span class="arithmatex">\\\((.+?)\\\)</span>', re.DOTALL)
_BLOCK = re.compile(r'<div class="arithmatex">\\\[(.+?)\\\]</div>', re.DOTALL)
PARAMS_MARKER = "<!-- tpfc:mavlink-params -->"
LAYOUT_MARKER = "<!-- tpfc:package-layout -->"
FOLDER_MARKER = re.compile(r"<!-- tpfc:modules (?P<folder>[\w/]+) (?P<pattern>[\w*.]+) -->")
LAYERS = ("controllers", "physics", "app")
_SENTENCE = re.compile(r"(.+?[.!?])(?:\s|$)", re.DOTALL)
_link_dir: Path | None = None


def on_startup(command: str, dirty: bool) -> None:
    """Let mkdocstrings (griffe) find the `tpfc` package under its own name."""
    global _link_dir
    _link_dir = Path(tempfile.mkdtemp(prefix="tpfc-docs-"))
    (_link_dir / "tpfc").symlink_to(ROOT, target_is_directory=True)
    sys.path.append(str(_link_dir))  # after the installed package, which is imported already


def on_shutdown() -> None:
    if _link_dir is not None:
        shutil.rmtree(_link_dir, ignore_errors=True)


def _number(value: float) -> str:
    return str(int(value)) if value == int(value) and abs(value) < 1e15 else f"{value:g}"


def mavlink_params() -> str:
    """The parameters `tpfc sim car` serves, in index order, with their ranges and rules."""
    from tpfc.app.domain.scenarios import load_scenario
    from tpfc.app.mavlink.vehicle.params import Params

    args = build_parser().parse_args(["sim", "car"])  # the command's defaults
    params = Params(
        load_scenario("car"),
        eps=args.eps,
        friction=args.friction,
        seed=args.seed,
        timeout=args.failsafe_timeout,
    )
    lines = ["| parameter | default | range | meaning | may change |", "|---|---|---|---|---|"]
    for p in params.table:
        lim = p.limit
        unit = f" {lim.unit}" if lim.unit else ""
        span = f"{'(' if lim.above else '['}{_number(lim.lower)}, {_number(lim.upper)}]{unit}"
        whole = ", whole" if lim.whole else ""
        when = "never (read-only)" if p.read_only else ("disarmed" if p.disarmed_only else "any time")
        if p.planning:
            when += "; the companion re-plans"
        doc = p.doc.replace("|", r"\|")
        lines.append(f"| `{p.name}` | {_number(p.value)} | {span}{whole} | {doc} | {when} |")
    return "\n".join(lines) + "\n"


def _summary(path: Path, sentence: bool = True) -> str:
    """The first sentence (or paragraph) of a module's docstring ("—" without one)."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    if not doc:
        return "—"
    paragraph = " ".join(doc.split("\n\n")[0].split())
    match = _SENTENCE.match(paragraph) if sentence else None
    return (match[1] if match else paragraph).replace("|", r"\|")


def module_table(match: re.Match[str]) -> str:
    """The modules of a folder matching a pattern, each with its docstring's first paragraph."""
    folder = ROOT / match["folder"]
    modules = sorted(folder.glob(match["pattern"]))
    if not modules:
        raise ValueError(f"{match[0]}: no module matches")
    lines = ["| file | what it covers |", "|---|---|"]
    lines += [f"| `{m.name}` | {_summary(m, sentence=False)} |" for m in modules]
    return "\n".join(lines) + "\n"


def package_layout() -> str:
    """Every package of the three layers, and each module in it with its docstring's first sentence."""
    lines: list[str] = []
    for layer in LAYERS:
        for init in sorted((ROOT / layer).rglob("__init__.py")):
            folder = init.parent
            modules = sorted(p for p in folder.glob("*.py") if p.name != "__init__.py")
            if not modules:
                continue
            rel = folder.relative_to(ROOT).as_posix()
            about = _summary(init)
            lines += [f"### `{rel}/`", "", *([about, ""] if about != "—" else [])]
            lines += ["| module | what it is |", "|---|---|"]
            lines += [f"| `{m.name}` | {_summary(m)} |" for m in modules]
            lines.append("")
    return "\n".join(lines)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace the command-reference, scenario-format and parameter markers by generated tables."""
    markdown = schema_doc.render_page(reference.render_page(markdown, build_parser()))
    if PARAMS_MARKER in markdown:
        markdown = markdown.replace(PARAMS_MARKER, mavlink_params())
    if LAYOUT_MARKER in markdown:
        markdown = markdown.replace(LAYOUT_MARKER, package_layout())
    return FOLDER_MARKER.sub(module_table, markdown)


def _mathml(match: re.Match[str], display: str) -> str:
    return convert(html.unescape(match[1]).strip(), display=display)


def on_page_content(content: str, page: Any, config: Any, files: Any) -> str:
    """Typeset the page's equations as MathML."""
    content = _BLOCK.sub(lambda m: f'<div class="math">{_mathml(m, "block")}</div>', content)
    return _INLINE.sub(lambda m: _mathml(m, "inline"), content)

"""Sphinx configuration of the robocosim docs (``make docs`` -> ``build/docs/html``).

Sphinx reads the Markdown pages of ``docs/`` through MyST and the docstrings through autodoc
(NumPy-style sections through napoleon). The demo page is written here from ``out/demo/`` when
``make demo`` has run, so the built site shows the demo's report and plots.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

project = "robocosim"
author = "robocosim"
copyright = "robocosim authors"  # noqa: A001 - Sphinx's name

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]
myst_heading_anchors = 3  # `page.md#a-heading` links resolve as on a forge
myst_enable_extensions = ["dollarmath"]
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = False
html_theme = "alabaster"
html_title = "robocosim"


PACKAGES = {
    "plant": "Robot models, kinematics, dynamics, human arm model, compiled CasADi functions.",
    "controllers": "NTSM trajectory controller, IK, IOIC with policy iteration, LQR validation, "
    "the HRI scenario and its monolithic reference.",
    "calibration": "Error models, identifiability, solvers, measurement simulators.",
    "fmus": "Port tables, pythonfmu shells, the FMU build, the native C FMUs.",
    "cosim": "Configs, the master, results, sweeps, the command line.",
}


def _api_pages() -> None:
    """``docs/_api/<package>.md``: one autodoc section per module, found by walking the package
    (a new module appears without editing the docs)."""
    import pkgutil

    dst = DOCS / "_api"
    shutil.rmtree(dst, ignore_errors=True)
    dst.mkdir()
    for package, summary in PACKAGES.items():
        names = sorted(
            m.name
            for m in pkgutil.walk_packages([str(ROOT / package)], prefix=f"{package}.")
            if not m.name.rsplit(".", 1)[-1].startswith("_")
        )
        lines = [f"# {package}", "", summary, ""]
        for name in [package, *names]:
            lines += [f"## {name}", "", "```{eval-rst}", f".. automodule:: {name}", "```", ""]
        (dst / f"{package}.md").write_text("\n".join(lines), encoding="utf-8")


def _demo_page() -> None:
    """``docs/_demo/index.md``: the demo's report with its plots, or how to produce them."""
    src = ROOT / "out" / "demo"
    dst = DOCS / "_demo"
    shutil.rmtree(dst, ignore_errors=True)
    dst.mkdir()
    report = src / "report.md"
    if report.is_file():
        for file in [*src.rglob("*.png"), *(m for m in src.rglob("*.md") if m != report)]:
            target = dst / file.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            if file.suffix == ".md":  # a report the demo's report links to: outside the toctree
                body = file.read_text(encoding="utf-8")
                target.write_text("---\norphan: true\n---\n" + body, encoding="utf-8")
            else:
                shutil.copy2(file, target)
        text = report.read_text(encoding="utf-8")
    else:
        text = "# The demo\n\nRun `make demo`, then `make docs`: its report and plots show here.\n"
    (dst / "index.md").write_text(text, encoding="utf-8")


_api_pages()
_demo_page()

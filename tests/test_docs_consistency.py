"""Statements of the docs that the code decides, checked against the code: the Gauss-Seidel
orders, the core dependencies, what a Python FMU needs in its host, the demo's configs."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _read(name: str) -> str:
    return " ".join((ROOT / name).read_text(encoding="utf-8").split())  # lines joined


def _order(text: str) -> tuple[str, ...]:
    return tuple(w.strip() for w in text.split(","))


def test_the_gauss_seidel_orders_the_docs_state_are_the_code_s():
    from controllers.monolithic import ORDER

    text = _read("docs/architecture.md")
    shipped = re.search(r"Gauss-Seidel order of the shipped configs .*?: `([a-z, ]+)`", text)
    default = re.search(r"\(`controllers\.monolithic\.ORDER`\) is `([a-z, ]+)`", text)
    assert shipped and default
    assert _order(default.group(1)) == ORDER
    for config in sorted((ROOT / "configs").glob("hri_kr5*.toml")):
        data = tomllib.loads(config.read_text())
        assert tuple(data["simulation"]["order"]) == _order(shipped.group(1)), config.name
    scenario = _read("docs/hri_scenario.md")
    assert f"`controllers.monolithic.ORDER`: `{', '.join(ORDER)}`" in scenario
    assert f"shipped configs use `{shipped.group(1)}`" in scenario


def test_the_readme_names_every_core_dependency():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    names = [re.split(r"[<>=!~ \[]", d)[0].lower() for d in deps]
    said = re.search(r"The core install .*? need: ([^.]*)\.", _read("README.md"))
    assert said
    listed = {w.strip().lower() for w in said.group(1).split(",")}
    listed = {"control" if w == "python-control" else w for w in listed}
    assert listed == set(names)


def test_the_fmu_docs_list_the_fmus_requirements():
    from fmus.build import REQUIREMENTS, SHELLS

    text = _read("docs/fmus/README.md")
    said = re.search(r"`resources/requirements\.txt` \(([^:;)]*)", text)
    assert said
    listed = {w.strip() for w in said.group(1).split(",")}
    assert listed == {re.split(r"[<>=]", r)[0] for r in REQUIREMENTS}
    counts = {"four": 4, "five": 5, "six": 6}
    for word in re.findall(r"\b(four|five|six) (?:Python )?FMUs\b", text):
        assert counts[word] == len(SHELLS), word


def test_the_readme_demo_section_names_the_demo_s_configs():
    from cosim.demo import CONFIG_FILES

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## What `make demo` shows") :].split("\n## ", 1)[0]
    for name in CONFIG_FILES:
        assert f"configs/{name}" in section, name
    assert "Four runs" in section

"""The HRI configs carry the monolithic wiring (controllers.monolithic.CONNECTIONS) as
cosim.hri_configs writes it. Truth: the master's own validation of each committed config,
resolved scalar by scalar against the FMUs, equals the monolithic wiring expanded over the port
tables."""

from __future__ import annotations

import shutil

import pytest

from controllers.monolithic import CONNECTIONS
from cosim import hri_configs
from cosim.config.validate import load_and_validate
from fmus.ports import SPECS

CONFIGS = hri_configs.configs()
MODELS = {"plant": "RobotPlant", "human": "Human", "ioic": "ImpedanceController",
          "ntsm": "TrajectoryController", "disturbance": "JointDisturbance"}


def test_there_are_seven_hri_configs():
    assert [p.name for p in CONFIGS] == [
        "hri_kr5.toml", "hri_kr5_1ms.toml", "hri_kr5_calibrated.toml", "hri_kr5_fmi3.toml",
        "hri_kr5_native.toml", "hri_kr5_nominal.toml", "hri_ur5.toml",
    ]


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_committed_config_carries_the_derived_connections(path):
    text = path.read_text(encoding="utf-8")
    assert hri_configs.render(text, path) == text, (
        f"configs/{path.name}: its connections differ from controllers.monolithic.CONNECTIONS; "
        f"run {hri_configs.COMMAND}"
    )


def _expected_links() -> set[tuple[str, str]]:
    links = set()
    for src, out, dst, inp, sl in CONNECTIONS:
        outs = SPECS[MODELS[src]].port(out).scalar_names()
        ins = SPECS[MODELS[dst]].port(inp).scalar_names()[sl]
        assert len(outs) == len(ins), (src, out, dst, inp)
        links |= {(f"{src}.{o}", f"{dst}.{i}") for o, i in zip(outs, ins, strict=True)}
    return links


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_the_master_resolves_each_config_to_the_monolithic_wiring(path):
    system = load_and_validate(path)
    names = [r.name for r in system.instances]
    got = {
        (f"{names[k.src]}.{k.src_port.name}", f"{names[k.dst]}.{k.dst_port.name}")
        for k in system.links
    }
    assert got == _expected_links()
    assert ("human.f[3]", "plant.f_ext[3]") in got  # the 1-based range of slice(0, 3)
    assert not any(dst == "plant.f_ext[4]" for _, dst in got)


def test_a_stale_config_is_named_and_rewritten(tmp_path, capsys):
    (tmp_path / "configs").mkdir()
    for path in CONFIGS:
        shutil.copy2(path, tmp_path / "configs" / path.name)
    stale = tmp_path / "configs" / "hri_kr5_1ms.toml"
    text = stale.read_text(encoding="utf-8")
    swapped = text.replace('"plant.q -> ntsm.q"', '"plant.qd -> ntsm.q"', 1)
    assert swapped != text
    stale.write_text(swapped, encoding="utf-8")
    assert hri_configs.main(["--check", "--root", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "configs/hri_kr5_1ms.toml: connections differ" in err and "make configs" in err
    assert "hri_kr5.toml" not in err
    assert hri_configs.main(["--root", str(tmp_path)]) == 0
    assert stale.read_text(encoding="utf-8") == text  # only the block changed back
    assert hri_configs.main(["--check", "--root", str(tmp_path)]) == 0


def test_a_config_without_a_connections_block_is_an_error(tmp_path, capsys):
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "hri_kr5.toml").write_text('[simulation]\nstop = 1.0\n')
    assert hri_configs.main(["--check", "--root", str(tmp_path)]) == 2
    assert "hri_kr5.toml: expected one 'connections = [' ... ']' block, found 0" in (
        capsys.readouterr().err
    )

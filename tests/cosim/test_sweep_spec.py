"""Sweep files (no cluster): expansion, deterministic run ids, errors naming file and key;
atomic run directories."""

from __future__ import annotations

import json
import os

import pytest

from cosim.cli import main
from cosim.common.problems import ConfigError
from cosim.sweep import store
from cosim.sweep.spec import load_sweep

CAL = """
[sweep]
kind = "calibration"
[base]
poses = 20
[grid]
sigma = [1e-5, 1e-4]
model = ["dh", "mdh", "poe"]
[random]
count = COUNT
seed = 3
[random.parameters]
seed = { integers = [0, 99] }
holdout = { uniform = [0.2, 0.4] }
"""


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_grid_times_random_in_order_with_stable_ids(tmp_path):
    spec = load_sweep(_write(tmp_path, CAL.replace("COUNT", "4")))
    runs = spec.runs()
    assert len(runs) == 2 * 3 * 4
    # the last grid key varies fastest, every grid point sees every random sample
    assert [r.params["model"] for r in runs[:12:4]] == ["dh", "mdh", "poe"]
    assert runs[0].params["seed"] == runs[4].params["seed"]
    assert all(0 <= r.params["seed"] <= 99 and isinstance(r.params["seed"], int) for r in runs)
    assert all(0.2 <= r.params["holdout"] <= 0.4 for r in runs)
    assert all(r.settings["poses"] == 20 and r.settings["method"] == "lm" for r in runs)
    ids = [r.id for r in runs]
    assert len(set(ids)) == len(ids)
    # same file, another load: the same ids; more samples keep the earlier ones
    assert [r.id for r in load_sweep(spec.path).runs()] == ids
    more = load_sweep(_write(tmp_path, CAL.replace("COUNT", "6"), "more.toml")).runs()
    assert [r.id for r in more if r.params in [q.params for q in runs]] == ids


def test_grid_only_and_base_only(tmp_path):
    spec = load_sweep(_write(tmp_path, '[sweep]\nkind = "hri"\n[grid]\nK_c = [100, 200]\n'))
    assert [r.params for r in spec.runs()] == [{"K_c": 100.0}, {"K_c": 200.0}]
    text = '[sweep]\nkind = "hri"\n[base]\nstop_time = 5\n'
    single = load_sweep(_write(tmp_path, text, "b.toml"))
    (run,) = single.runs()
    assert run.params == {} and run.settings["stop_time"] == 5.0


@pytest.mark.parametrize(
    "text, key, words",
    [
        ('[sweep]\nkind = "montecarlo"\n', "sweep.kind", "expected one of"),
        ('[sweep]\nkind = "hri"\n[grid]\nK_cc = [1, 2]\n', "grid.K_cc", "did you mean 'K_c'"),
        ('[sweep]\nkind = "hri"\n[grid]\nK_c = 500\n', "grid.K_c", "non-empty list"),
        ('[sweep]\nkind = "hri"\n[grid]\nK_c = [500, "stiff"]\n', "grid.K_c[1]", "a number"),
        ('[sweep]\nkind = "hri"\n[grid]\nstep = [-0.01]\n', "grid.step[0]", "out of range"),
        (
            '[sweep]\nkind = "hri"\n[grid]\nalgorithm = ["newton"]\n',
            "grid.algorithm[0]",
            "'jacobi'",
        ),
        (
            '[sweep]\nkind = "calibration"\n[random]\ncount = 2\n[random.parameters]\n'
            "poses = { uniform = [5, 9] }\n",
            "random.parameters.poses.uniform",
            "integers",
        ),
        (
            '[sweep]\nkind = "calibration"\n[random]\ncount = 2\n[random.parameters]\n'
            "sigma = { gauss = [0, 1] }\n",
            "random.parameters.sigma",
            "one distribution",
        ),
        (
            '[sweep]\nkind = "calibration"\n[random]\ncount = 0\n[random.parameters]\n'
            "sigma = { uniform = [0, 1] }\n",
            "random.count",
            "positive integer",
        ),
        (
            '[sweep]\nkind = "calibration"\n[random]\ncount = 2\n[random.parameters]\n'
            "sigma = { loguniform = [0, 1] }\n",
            "random.parameters.sigma.loguniform",
            "0 < low",
        ),
        (
            '[sweep]\nkind = "calibration"\n[grid]\nsigma = [1e-5]\n[random]\ncount = 2\n'
            "[random.parameters]\nsigma = { uniform = [0, 1] }\n",
            "random.parameters.sigma",
            "also in [grid]",
        ),
        ('[sweep]\nkind = "hri"\n[metrics]\nx = { of = "a.b" }\n', "metrics", 'kind = "cosim"'),
        ('[sweep]\nkind = "cosim"\n', "base.config", "required"),
        ('[sweep]\nkind = "cosim"\n[base]\nconfig = "nope.toml"\n', "base.config", "not found"),
        ('[sweep]\nkind = "hri"\n[sweeep]\n', "sweeep", "did you mean 'sweep'"),
        ("[sweep\n", "", "not valid TOML"),
    ],
)
def test_bad_sweep_files_name_the_file_and_key(tmp_path, text, key, words):
    path = _write(tmp_path, text, "bad_sweep.toml")
    with pytest.raises(ConfigError) as e:
        load_sweep(path)
    msg = str(e.value)
    assert f"bad_sweep.toml: {key}:" in msg if key else "bad_sweep.toml:" in msg
    assert words in msg


def test_cosim_parameters_are_checked_against_the_base_config(tmp_path):
    _write(
        tmp_path,
        '[simulation]\nstop = 1.0\nstep = 0.1\n[instances.ramp]\nfmu = "r.fmu"\n',
        "sys.toml",
    )
    text = (
        '[sweep]\nkind = "cosim"\n[base]\nconfig = "sys.toml"\n[grid]\n"rmp.slope" = [1]\n'
        '"justaname" = [1]\n[metrics]\nm = { of = "ramp.y", stat = "median" }\n'
    )
    with pytest.raises(ConfigError) as e:
        load_sweep(_write(tmp_path, text))
    msg = str(e.value)
    assert "s.toml: grid.rmp.slope: 'rmp.slope': the base config has no instance 'rmp'" in msg
    assert "(did you mean 'ramp'?)" in msg
    assert "s.toml: grid.justaname:" in msg and "instance.variable" in msg
    assert "s.toml: metrics.m.stat: expected one of" in msg


def test_cli_bad_sweep_exits_2_without_traceback(tmp_path, capsys):
    path = _write(tmp_path, '[sweep]\nkind = "hri"\n[grid]\nK_c = [-5]\n', "neg.toml")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "neg.toml: grid.K_c[0]: 'K_c'" in err and "Traceback" not in err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: no such sweep file" in capsys.readouterr().err
    assert main(["sweep", str(path), "--workers", "0"]) == 2


def test_a_run_directory_is_committed_once(tmp_path):
    first = store.new_temp_dir(tmp_path, "abc")
    store.write_json(first / store.STATUS, {"attempt": 1})
    assert store.commit(first, tmp_path, "abc")
    second = store.new_temp_dir(tmp_path, "abc")
    store.write_json(second / store.STATUS, {"attempt": 2})
    assert not store.commit(second, tmp_path, "abc")  # the retry is discarded
    assert not second.exists()
    assert store.read_status(tmp_path, "abc") == {"attempt": 1}
    assert store.read_status(tmp_path, "nothing") is None
    leftover = store.new_temp_dir(tmp_path, "half")
    store.clear_temp(tmp_path)
    assert not leftover.exists()
    assert sorted(os.listdir(store.runs_dir(tmp_path))) == ["abc"]
    assert json.loads((store.run_dir(tmp_path, "abc") / "status.json").read_text())["attempt"] == 1


def test_robot_files_are_relative_to_the_sweep_file_and_ids_survive_a_move(tmp_path):
    text = '[sweep]\nkind = "calibration"\n[base]\nrobot = "robots/mine.toml"\n'
    a = load_sweep(_write(tmp_path, text)).runs()[0]
    (tmp_path / "moved").mkdir()
    b = load_sweep(_write(tmp_path / "moved", text)).runs()[0]
    assert a.settings["robot"] == str((tmp_path / "robots" / "mine.toml").resolve())
    assert b.settings["robot"] == str((tmp_path / "moved" / "robots" / "mine.toml").resolve())
    assert a.settings["true_robot"] == "kr5_arc_true"  # catalog names stay names
    assert a.id == b.id

"""Observers: the progress bar draws only on a terminal; the summary counts what ran."""

from __future__ import annotations

import io

from cosim.engine.master import run
from cosim.engine.mock import MockComponent, mock_system
from cosim.engine.observers import ProgressBar


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def _system():
    m = MockComponent("M", outputs={"y": 0.0}, step=lambda t, h, v: v.update(y=t))
    return mock_system({"m": m}, [], stop=2.0, step=0.001, decimation={"m": 3}), m


def _swap(pair):
    system, m = pair
    return system, {"m": m}


def test_progress_bar_is_quiet_when_not_a_terminal():
    system, m = _system()
    pipe = io.StringIO()
    r = run(system, {"m": m}, observers=[ProgressBar(pipe, min_interval=0.0, delay=0.0)])
    assert r.ok and pipe.getvalue() == ""


def test_progress_bar_draws_on_a_terminal_and_the_summary_counts_steps():
    system, m = _system()
    tty = FakeTTY()
    r = run(system, {"m": m}, observers=[ProgressBar(tty, min_interval=0.0, delay=0.0)])
    out = tty.getvalue()
    assert "100.0%" in out and out.count("\r") >= 100 and out.endswith("\n")
    s = r.summary
    assert s["macro_steps"] == 2000 and s["fmu_steps"] == {"m": 667}  # ceil(2000 / 3)
    assert s["final_time"] == 2.0 and s["status"] == "ok"
    quiet = FakeTTY()  # a short run on a terminal, with the default 1 s delay: no bar
    run(*_swap(_system()), observers=[ProgressBar(quiet)])
    assert quiet.getvalue() == ""
    assert abs(s["real_time_factor"] - 2.0 / s["wall_time_s"]) < 1e-9 * s["real_time_factor"]

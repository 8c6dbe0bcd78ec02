"""How far a run's step is from converged: a Richardson estimate from a second run at h/2.

A co-simulation with macro step ``h`` differs from its limit ``h -> 0`` by ``e(h) ~ C h^p``,
with ``p = 1`` where any connection holds its value over the step (zero-order hold) and
``p = 2`` where every Real connection passes its derivative (:mod:`cosim.engine.derivatives`). The
same system run at ``h/2`` gives ``y_h - y_{h/2} ~ C h^p (1 - 2^-p)``, so

    e(h) ~ (y_h - y_{h/2}) 2^p / (2^p - 1)

at every time both runs recorded. :func:`richardson` gives, per recorded signal, the largest
estimated error, its time and the RMS over those times; ``robocosim run --error-estimate``
prints them and stores them in ``summary.json`` (``error_estimate``). The estimate is of the
whole step-size error: coupling, and the FMUs' own integration where it is tied to the step.

Examples
--------
Two runs of ``y = t^2`` stepped with a first-order error ``h t`` (the closed form at ``h`` and
``h/2``): the estimate is that error.

>>> import numpy as np
>>> from cosim.results.error_estimate import richardson
>>> t = np.linspace(0.0, 1.0, 11)
>>> coarse, fine = t**2 + 0.1 * t, t**2 + 0.05 * t
>>> est = richardson(t, coarse[:, None], t, fine[:, None], ["y"], order=1)
>>> round(est["signals"]["y"]["max"], 12), est["signals"]["y"]["time_of_max"]
(0.1, 1.0)
"""

from __future__ import annotations

from typing import Any

import numpy as np


def assumed_order(system: Any) -> int:
    """The order ``p`` of the step-size error: 2 when every Real connection passes its
    derivative, else 1.

    Parameters
    ----------
    system : cosim.config.validate.System
        The validated system.

    Returns
    -------
    int
        1 or 2.
    """
    from cosim.engine.derivatives import decide

    real = [d for lk, d in zip(system.links, decide(system), strict=True)
            if lk.src_port.type == "Real"]  # fmt: skip
    return 2 if real and all(d.order >= 1 for d in real) else 1


def richardson(
    times: np.ndarray,
    data: np.ndarray,
    fine_times: np.ndarray,
    fine_data: np.ndarray,
    names: list[str],
    order: int,
) -> dict[str, Any]:
    """The Richardson estimate of the error of ``data`` (step h) from ``fine_data`` (h/2).

    Parameters
    ----------
    times : numpy.ndarray
        Sample times of the run at h [s], shape (n,).
    data : numpy.ndarray
        Its samples, shape (n, len(names)).
    fine_times : numpy.ndarray
        Sample times of the run at h/2 [s].
    fine_data : numpy.ndarray
        Its samples, same columns.
    names : list of str
        The columns (``instance.variable``).
    order : int
        The error's order ``p`` (:func:`assumed_order`).

    Returns
    -------
    dict
        ``{"order", "times_compared", "signals": {name: {"max", "time_of_max", "rms"}}}``
        (in the signal's unit; NaN for columns that are not numbers); the times compared are
        those both runs recorded (within 1e-9 of the step).

    Raises
    ------
    ValueError
        When the runs share no sample time.
    """
    span = float(times[-1] - times[0]) if len(times) > 1 else 1.0
    tol = 1e-9 * max(span, 1.0)
    j = np.clip(np.searchsorted(fine_times, times), 0, len(fine_times) - 1)
    j_left = np.clip(j - 1, 0, len(fine_times) - 1)
    left_closer = np.abs(fine_times[j_left] - times) < np.abs(fine_times[j] - times)
    j = np.where(left_closer, j_left, j)
    common = np.abs(fine_times[j] - times) <= tol
    if not np.any(common):
        raise ValueError("the runs at h and h/2 recorded no common time")
    factor = 2.0**order / (2.0**order - 1.0)
    diff = (data[common] - fine_data[j[common]]) * factor
    at = times[common]
    signals = {}
    for c, name in enumerate(names):
        e = np.abs(diff[:, c])
        if not np.all(np.isfinite(e)):
            signals[name] = {"max": float("nan"), "time_of_max": float("nan"), "rms": float("nan")}
            continue
        k = int(np.argmax(e))
        signals[name] = {
            "max": float(e[k]),
            "time_of_max": float(at[k]),
            "rms": float(np.sqrt(np.mean(e**2))),
        }
    return {"order": int(order), "times_compared": int(np.count_nonzero(common)),
            "signals": signals}  # fmt: skip


def lines(estimate: dict[str, Any], step: float) -> list[str]:
    """The console report of an estimate: a header and one line per signal, largest first.

    Parameters
    ----------
    estimate : dict
        A :func:`richardson` result.
    step : float
        The run's macro step h [s].

    Returns
    -------
    list of str
        The lines.
    """
    sig = estimate["signals"]
    head = (
        f"  error estimate (Richardson, runs at h = {step:g} s and h/2, error order "
        f"{estimate['order']}, {estimate['times_compared']} common times):"
    )
    order = sorted(sig, key=lambda n: -np.nan_to_num(sig[n]["max"], nan=-1.0))
    width = max((len(n) for n in order), default=0)
    body = [
        f"    {n:<{width}}  max {sig[n]['max']:.3g} at t = {sig[n]['time_of_max']:g} s, "
        f"RMS {sig[n]['rms']:.3g}"
        for n in order
    ]
    return [head, *body]

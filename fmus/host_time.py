"""The time a host sends, and the time a model is stepped by.

Hosts step FMUs in different time arithmetic, and an FMU must give the same numbers in all of
them:

- fmpy counts steps: ``t = start + n h`` with ``h = t_next - t`` (so ``h`` varies in its last
  bits);
- the Ecos engine accumulates ``t += h`` with a constant ``h``;
- OMSimulator passes a running sum and ``h = t_next - t``; after 1200 steps of 10 ms it is at
  11.99999999999979 s and adds a last step of 2.1e-13 s to reach its stop time.

A communication point may therefore differ from the instance's clock (the host's previous point
plus its step) by the rounding of the host's arithmetic: :func:`time_tolerance`, 1e-6 of the
grid step (:func:`grid_step` of the first step the instance took) plus 1e-12 of ``|t|``. Within
it the model is stepped on the grid ``start + n grid`` (:func:`model_step`): the times are
rounded to it and a step between two neighbouring grid points is exactly ``grid``, so the three
hosts give the model the same times and steps, bit for bit. A step no longer than the tolerance
is a rounding residue, not a step: the clock moves, the model and its outputs stay (a
sample-and-hold controller would otherwise emit the next command at the stop time, an output
jump of a whole step's change). Other steps (variable steps, steps off the grid) reach the model
as the host sends them. The native FMUs do the same (``rcs_model_step`` in
``fmus/native/fmi2_wrapper.c``).

Examples
--------
A host that accumulates ``t += h`` ten times from 0 with ``h = 0.1`` reaches
0.9999999999999999; the model is stepped from ``10 h = 1.0``, as a host that counts steps
would give it, and OMSimulator's residue step of 2.1e-13 s at 12 s is no step:

>>> t = 0.0
>>> for _ in range(10):
...     t += 0.1
>>> t, model_step(0.0, 0.1, t, 0.1)
(0.9999999999999999, (1.0, 0.1))
>>> model_step(0.0, 0.01, 11.99999999999979, 2.1e-13)
(12.0, 0.0)
>>> model_step(0.0, 0.1, 0.95, 0.1)  # half a step off the grid: as sent
(0.95, 0.1)
"""

from __future__ import annotations

import math

#: Allowed mismatch of a communication point, as a fraction of the grid step.
TIME_TOLERANCE = 1e-6
#: Allowed mismatch of a communication point, as a fraction of ``|t|`` (accumulated rounding).
TIME_RESOLUTION = 1e-12


def time_tolerance(grid: float, t: float) -> float:
    """The mismatch allowed between a host's time and the instance's clock.

    Parameters
    ----------
    grid : float
        The grid step [s]: the instance's first step (the current step before it is taken).
    t : float
        The host's communication point [s].

    Returns
    -------
    float
        ``TIME_TOLERANCE grid + TIME_RESOLUTION |t|`` [s].
    """
    return TIME_TOLERANCE * grid + TIME_RESOLUTION * abs(t)


def grid_step(h: float) -> float:
    """The grid step of a first step ``h``: rounded to 12 significant digits when that is
    within :data:`TIME_TOLERANCE` ``h`` (the step the user wrote, 0.01 s, from a host's
    ``3.71 - 3.7 = 0.009999999999999787`` s), else ``h``.

    Parameters
    ----------
    h : float
        The first communication step [s] (> 0).

    Returns
    -------
    float
        The grid step [s].

    Examples
    --------
    >>> grid_step(3.71 - 3.7), grid_step(1 / 3)
    (0.01, 0.333333333333)
    """
    rounded = float(f"{h:.12g}")
    return rounded if abs(rounded - h) <= TIME_TOLERANCE * h else h


def _on_grid(start: float, grid: float, t: float) -> tuple[float, float]:
    """``t`` rounded to ``start + n grid`` when within the tolerance, and ``n`` (else NaN)."""
    n = float(round((t - start) / grid))
    counted = start + n * grid
    if abs(counted - t) <= time_tolerance(grid, t):
        return counted, n
    return t, math.nan


def model_step(start: float, grid: float, t: float, h: float) -> tuple[float, float]:
    """The model's view of the host's step ``(t, h)`` (module docstring).

    Parameters
    ----------
    start : float
        The experiment's start time [s].
    grid : float
        The grid step [s] (> 0): :func:`grid_step` of the instance's first step.
    t : float
        The host's communication point [s].
    h : float
        The host's communication step [s] (> 0).

    Returns
    -------
    model_t : float
        The time the model is stepped from [s].
    model_h : float
        The model's step [s]; 0 when the host's step is a rounding residue (the model is not
        stepped).
    """
    model_t, n0 = _on_grid(start, grid, t)
    end, n1 = _on_grid(start, grid, t + h)
    if h <= time_tolerance(grid, t) or not end > model_t:
        return model_t, 0.0
    if n1 == n0 + 1:
        return model_t, grid
    if math.isnan(n1):  # the end is off the grid: the host's step, from the rounded start
        return model_t, h + (t - model_t)
    return model_t, end - model_t


class HostClock:
    """An instance's clock: the host's time, the grid, and the check of each communication point.

    Parameters
    ----------
    start : float, optional
        The experiment's start time [s] (default 0).

    Attributes
    ----------
    start : float
        The start time [s].
    time : float
        The host's last communication point plus its step, or ``start`` [s].
    grid : float
        :func:`grid_step` of the first step taken [s] (0 before it).
    """

    def __init__(self, start: float = 0.0) -> None:
        self.start = float(start)
        self.time = float(start)
        self.grid = 0.0

    def check(self, t: float, h: float) -> tuple[float, float]:
        """Check the host's step and give the model's (:func:`model_step`).

        Parameters
        ----------
        t : float
            The host's communication point [s].
        h : float
            The host's communication step [s].

        Returns
        -------
        tuple of float
            ``(model_t, model_h)``; ``model_h`` is 0 for a rounding residue.

        Raises
        ------
        ValueError
            When ``t`` or ``h`` is not finite, ``h`` is not positive, or ``t`` is farther from
            the instance's time than :func:`time_tolerance` (the message names both times).
        """
        if not (math.isfinite(t) and math.isfinite(h) and h > 0):
            raise ValueError(
                f"currentCommunicationPoint = {t!r}, communicationStepSize = {h!r}; expected "
                "finite values and a step > 0"
            )
        grid = self.grid if self.grid > 0 else grid_step(h)
        tol = time_tolerance(grid, t)
        if abs(t - self.time) > tol:
            raise ValueError(
                f"currentCommunicationPoint = {t:.16g} s, but the instance is at t = "
                f"{self.time:.16g} s (tolerance {tol:.3g} s); nothing was done"
            )
        return model_step(self.start, grid, t, h)

    def advance(self, t: float, h: float, stepped: bool) -> None:
        """Move the clock to the end of the host's step ``t + h`` [s].

        Parameters
        ----------
        t : float
            The host's communication point [s].
        h : float
            The host's communication step [s].
        stepped : bool
            Whether the model was stepped (the first such step sets the grid).
        """
        if stepped and self.grid == 0.0:
            self.grid = grid_step(h)
        self.time = t + h

    def get_state(self) -> list[float]:
        """``[start, time, grid]`` (for FMU states).

        Returns
        -------
        list of float
            The clock [s].
        """
        return [self.start, self.time, self.grid]

    def set_state(self, state: list[float]) -> None:
        """Restore a :meth:`get_state` result.

        Parameters
        ----------
        state : list of float
            ``[start, time, grid]`` [s].
        """
        self.start, self.time, self.grid = (float(v) for v in state)

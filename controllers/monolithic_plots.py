"""PNG figures of a monolithic HRI run, like those of Liu et al. (2025): tracking error,
interaction force, impedance parameters over time, learned vs optimal gain.

``python -m controllers.monolithic_plots OUT_DIR [--step 0.01] [--algorithm jacobi]
[--stop-time 12]`` runs the default scenario and writes the figures.

matplotlib comes with the ``robocosim[plots]`` extra and is imported (with the non-interactive
``Agg`` backend) only when a figure is drawn, so this module imports without it; without it
:func:`plot_results` raises :class:`plant.extras.MissingExtraError` and the command exits 2
with that message, before it simulates.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from plant.extras import MissingExtraError, lazy_extra, require_extra

plt = lazy_extra("plots", "matplotlib.pyplot")  # Agg backend, imported on first use

AXES = ("x", "y", "z")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_results(results: dict, out_dir: str | Path, prefix: str = "hri") -> list[Path]:
    """Write the four figures of ``results`` (from :func:`controllers.monolithic.run_monolithic`).

    The figures: task-space tracking error [mm] and joint error [rad], human force [N],
    impedance parameters over time, and the gains ``K_0``, learned and optimal per axis.

    Parameters
    ----------
    results : dict
        The run: ``"time"`` [s], the signals ``"human.x_d"``, ``"plant.x"``, ``"ntsm.e"``,
        ``"human.f"``, ``"ioic.M_d"``, ``"ioic.B_d"``, ``"ioic.K_d"``, ``"ioic.gain"`` (one row
        per time) and ``"meta"`` (``algorithm``, ``step`` [s], ``optimal_gain``,
        ``learned_gain`` or None).
    out_dir : str or pathlib.Path
        Folder of the PNG files (created if missing).
    prefix : str, optional
        Start of the file names (default ``"hri"``).

    Returns
    -------
    list of pathlib.Path
        ``<prefix>_tracking_error.png``, ``_interaction_force.png``, ``_impedance.png`` and
        ``_gains.png`` in ``out_dir``.

    Raises
    ------
    plant.extras.MissingExtraError
        When matplotlib (the ``robocosim[plots]`` extra) is not installed; nothing is written.
    """
    require_extra("plots", "matplotlib")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = results["time"]
    meta = results["meta"]
    tag = f"{meta['algorithm']}, h = {meta['step'] * 1e3:g} ms"
    paths = []

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    err = results["human.x_d"] - results["plant.x"]
    for i, name in enumerate(AXES):
        ax1.plot(t, err[:, i] * 1e3, label=f"e_{name} = x_d - x")
    ax1.set_ylabel("task error [mm]")
    ax1.legend(loc="upper right")
    ax1.set_title(f"Tracking error ({tag})")
    ax2.semilogy(t, np.maximum(np.abs(results["ntsm.e"]), 1e-12))
    ax2.set_ylabel("|joint error| [rad]")
    ax2.set_xlabel("t [s]")
    paths.append(_save(fig, out / f"{prefix}_tracking_error.png"))

    fig, ax = plt.subplots(figsize=(8, 3.5))
    for i, name in enumerate(AXES):
        ax.plot(t, results["human.f"][:, i], label=f"f_{name}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("interaction force [N]")
    ax.set_title(f"Human force ({tag})")
    ax.legend(loc="upper right")
    paths.append(_save(fig, out / f"{prefix}_interaction_force.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, key, unit in zip(axs, ("M_d", "B_d", "K_d"), ("kg", "N·s/m", "N/m"), strict=True):
        for i, name in enumerate(AXES):
            ax.plot(t, results[f"ioic.{key}"][:, i], label=name)
        ax.set_ylabel(f"{key} [{unit}]")
    axs[0].legend(loc="upper right")
    axs[0].set_title(f"Impedance parameters ({tag})")
    axs[-1].set_xlabel("t [s]")
    paths.append(_save(fig, out / f"{prefix}_impedance.png"))

    fig, axs = plt.subplots(1, 3, figsize=(10, 3.5))
    K_opt = meta["optimal_gain"]
    K_learned = meta["learned_gain"]
    K0 = results["ioic.gain"][0]
    labels = ("K_1 = K_d/M_d", "K_2 = B_d/M_d", "K_3 = 1/M_d")
    width = 0.25
    idx = np.arange(3)
    for j, ax in enumerate(axs):
        ax.bar(idx - width, K0[:, j], width, label="K_0")
        if K_learned is not None:
            ax.bar(idx, K_learned[:, j], width, label="learned")
        ax.bar(idx + width, K_opt[:, j], width, label="optimal (python-control)")
        ax.set_xticks(idx, AXES)
        ax.set_title(labels[j])
    axs[0].legend(fontsize=8)
    fig.suptitle(f"Learned vs optimal gain per axis ({tag})")
    paths.append(_save(fig, out / f"{prefix}_gains.png"))
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line: run the default scenario and write the figures.

    Parameters
    ----------
    argv : list of str or None, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 2 for bad input or a missing ``robocosim[plots]`` extra (one line on
        stderr, no traceback).
    """
    from controllers.monolithic import ALGORITHMS, run_monolithic
    from controllers.scenario import default_scenario

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir")
    parser.add_argument("--step", type=float, default=0.01)
    parser.add_argument("--algorithm", default="jacobi", choices=ALGORITHMS)
    parser.add_argument("--stop-time", type=float, default=12.0)
    args = parser.parse_args(argv)
    try:
        require_extra("plots", "matplotlib")  # before the run, not after it
        results = run_monolithic(default_scenario(step=args.step), args.algorithm, args.stop_time)
    except (ValueError, RuntimeError, MissingExtraError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for p in plot_results(results, args.out_dir, prefix=f"hri_{args.algorithm}_{args.step:g}"):
        print(p)
    m = results["meta"]
    print(
        f"real-time factor {m['real_time_factor']:.2f} ({m['n_steps']} steps, "
        f"{m['wall_time']:.2f} s wall)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

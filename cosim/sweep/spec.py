"""Sweep files: a base run plus a grid and/or seeded random samples of parameters.

A sweep TOML (schema in ``docs/sweeps.md``) is read into a :class:`SweepSpec`; every problem is
reported at once as a :class:`cosim.common.problems.ConfigError` naming the file and the key.
:meth:`SweepSpec.runs` expands it into :class:`RunSpec` s, in a fixed order: the grid's
cartesian product (keys in file order, the last key varying fastest), each point combined with
every random sample. Random samples are drawn from ``numpy.random.default_rng(random.seed)``,
sample by sample, so raising ``random.count`` keeps the earlier samples (and their run ids).

A run's id is the first 16 hex digits of the SHA-256 of its kind, its settings as written (the
base with the run's parameters applied) and, for co-simulations, its metric definitions: equal
settings give equal ids, in any process, so finished runs are found again (resumable sweeps).

Examples
--------
A 2-point grid times 3 random samples is 6 runs, the grid's last key varying slowest of all
(the samples vary fastest); the same file read again gives the same ids.

>>> import tempfile
>>> from pathlib import Path
>>> path = Path(tempfile.mkdtemp()) / "study.toml"
>>> _ = path.write_text('''
... [sweep]
... kind = "calibration"
... [grid]
... poses = [20, 40]
... [random]
... count = 3
... seed = 7
... [random.parameters]
... sigma = { loguniform = [1e-6, 1e-4] }
... ''')
>>> spec = load_sweep(path)
>>> spec.swept, len(spec.runs())
(['poses', 'sigma'], 6)
>>> [r.params["poses"] for r in spec.runs()]
[20, 20, 20, 40, 40, 40]
>>> all(1e-6 <= r.params["sigma"] <= 1e-4 for r in spec.runs())
True
>>> [r.id for r in spec.runs()] == [r.id for r in load_sweep(path).runs()]
True
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.common.problems import Problems, suggest
from cosim.config.schema import REF_RE

KINDS = ("cosim", "hri", "calibration")
TOP_KEYS = ("sweep", "base", "grid", "random", "metrics")
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "integers", "choice")
STATS = ("final", "initial", "max", "min", "mean", "rms", "max_abs")


@dataclass(frozen=True)
class Setting:
    """One known setting of a run kind: its Python type, a check, what it means (with units).

    Parameters
    ----------
    type : type
        The Python type of a value (``float`` also takes an integer, ``int`` an integral float).
    default : Any
        The value of a run that does not set it (None: the run kind's own default).
    doc : str
        What it means, with its unit in brackets; quoted in error messages.
    check : callable, optional
        ``check(value) -> bool``, False for values the kind cannot run at all (a value out of
        range is a ConfigError); None: every value of the type.
    choices : tuple, optional
        The only values allowed; empty: any value that passes ``check``.
    """

    type: type
    default: Any
    doc: str
    check: Any = None  # callable(value) -> bool, for values the kind cannot run at all
    choices: tuple = ()


def _positive(v: float) -> bool:
    return v > 0


def _non_negative(v: float) -> bool:
    return v >= 0


#: The monolithic HRI reference simulation (controllers.monolithic), no FMUs.
HRI_SETTINGS: dict[str, Setting] = {
    "step": Setting(float, 0.01, "communication step h [s]", _positive),
    "stop_time": Setting(float, 12.0, "simulated time [s]", _positive),
    "algorithm": Setting(str, "jacobi", "master algorithm", choices=("jacobi", "gauss-seidel")),
    "K_c": Setting(float, 500.0, "human arm stiffness, every axis [N/m]", _positive),
    "K_h": Setting(float, 0.2, "human time constant, every axis [s]", _positive),
    "K_f": Setting(float, 1.0, "human force gain, every axis [-]", _positive),
    "disturbance_scale": Setting(
        float, 1.0, "factor on the default joint disturbance amplitudes [-]", _non_negative
    ),
    "mass_scale": Setting(
        float, 0.9, "controller model masses / plant masses (model error) [-]", _positive
    ),
}

#: A simulated laser-tracker calibration (calibration.simulate + calibration.calibrate).
CALIBRATION_SETTINGS: dict[str, Setting] = {
    "robot": Setting(str, "kr5_arc", "nominal robot (catalog name or robot TOML path)"),
    "true_robot": Setting(str, "kr5_arc_true", "robot the measurements are simulated from"),
    "model": Setting(str, "dh", "error model", choices=("dh", "mdh", "poe")),
    "method": Setting(str, "lm", "solver", choices=("lm", "ipopt", "pso", "ldpso-bt")),
    "poses": Setting(int, 30, "measured poses (training + held out)", _positive),
    "sigma": Setting(float, 1e-5, "tracker noise per axis [m]", _non_negative),
    "holdout": Setting(
        float, 0.3, "held-out fraction of the poses, in [0, 1)", lambda v: 0 <= v < 1
    ),
    "seed": Setting(int, 0, "seed of poses, noise and split", _non_negative),
    "iterations": Setting(
        int, 100, "solver iterations (pso / ldpso-bt: swarm iterations)", _positive
    ),
}

#: Settings of a co-simulation run besides ``inst.var`` parameters.
COSIM_SETTINGS: dict[str, Setting] = {
    "config": Setting(
        str, None, "co-simulation config (TOML or .ssp/.ssd), relative to the sweep file"
    ),
    "stop_time": Setting(float, None, "override simulation.stop [s]", _positive),
    "step": Setting(float, None, "override simulation.step [s]", _positive),
}

SETTINGS = {"hri": HRI_SETTINGS, "calibration": CALIBRATION_SETTINGS, "cosim": COSIM_SETTINGS}


@dataclass(frozen=True)
class Metric:
    """A co-simulation metric: ``stat`` of variable ``of`` (or of ``of[0] - of[1]``).

    A vector name (``plant.x`` for ``plant.x[1..3]``) is reduced to its Euclidean norm per
    sample before the statistic is taken.

    Parameters
    ----------
    name : str
        The metric's column in the summary table.
    of : tuple of str
        One ``instance.variable`` or two (the metric is taken of their difference, per sample).
    stat : str
        One of :data:`STATS`: ``final``, ``initial``, ``max``, ``min``, ``mean``, ``rms``,
        ``max_abs``, over the recorded samples.
    """

    name: str
    of: tuple[str, ...]
    stat: str

    def to_dict(self) -> dict[str, Any]:
        """The metric as plain data (run ids hash it; workers receive it).

        Returns
        -------
        dict
            ``{"name": ..., "of": [...], "stat": ...}``.
        """
        return {"name": self.name, "of": list(self.of), "stat": self.stat}


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Parameters
    ----------
    id : str
        16 hex digits (:func:`run_id`): the run's directory name and task key.
    index : int
        Position in the sweep, from 0.
    kind : str
        ``cosim``, ``hri`` or ``calibration``.
    params : dict
        The swept parameters' values of this run.
    settings : dict
        The base settings with ``params`` applied (robot TOML paths made absolute).
    metrics : tuple of Metric, optional
        The co-simulation metrics (empty for the other kinds, whose metrics are fixed).
    config_path : str or None, optional
        For ``cosim``, the absolute path of the base config; None otherwise.
    """

    id: str
    index: int
    kind: str
    params: dict[str, Any]
    settings: dict[str, Any]
    metrics: tuple[Metric, ...] = ()
    config_path: str | None = None  # cosim: absolute path of the base config

    def to_dict(self) -> dict[str, Any]:
        """The resolved run as plain data.

        Returns
        -------
        dict
            ``id``, ``index``, ``kind``, ``params``, ``settings``, ``metrics`` (list of dicts),
            ``config_path``: what is written to ``runs/<id>/run.json`` and sent to a worker.
        """
        return {
            "id": self.id,
            "index": self.index,
            "kind": self.kind,
            "params": self.params,
            "settings": self.settings,
            "metrics": [m.to_dict() for m in self.metrics],
            "config_path": self.config_path,
        }


@dataclass
class SweepSpec:
    """A parsed, checked sweep file (:func:`load_sweep`).

    Parameters
    ----------
    path : Path
        The sweep file, absolute; relative paths in it are relative to its folder.
    name : str
        ``sweep.name`` (default: the file's stem).
    kind : str
        ``cosim``, ``hri`` or ``calibration``.
    base : dict
        The base run's settings: the kind's defaults (:data:`SETTINGS`) updated by ``[base]``.
    grid : dict of str to list, optional
        ``[grid]``: parameter -> its values, in file order.
    random_count : int, optional
        ``random.count``: the number of random samples (0 without ``[random]``).
    random_seed : int, optional
        ``random.seed`` of :func:`numpy.random.default_rng`.
    random : dict of str to tuple, optional
        ``random.parameters``: parameter -> (distribution, its arguments).
    metrics : tuple of Metric, optional
        ``[metrics]`` of a co-simulation sweep.
    """

    path: Path
    name: str
    kind: str
    base: dict[str, Any]
    grid: dict[str, list[Any]] = field(default_factory=dict)
    random_count: int = 0
    random_seed: int = 0
    random: dict[str, tuple[str, Any]] = field(default_factory=dict)
    metrics: tuple[Metric, ...] = ()

    @property
    def swept(self) -> list[str]:
        """Names of the swept parameters, grid first, then random, each in file order.

        Returns
        -------
        list of str
            The parameter names.
        """
        return list(self.grid) + list(self.random)

    @property
    def config_path(self) -> Path | None:
        """The base co-simulation config, absolute.

        Returns
        -------
        Path or None
            ``base.config`` resolved against the sweep file's folder; None for the kinds that
            have no config.
        """
        if self.kind != "cosim":
            return None
        return (self.path.parent / self.base["config"]).resolve()

    def samples(self) -> list[dict[str, Any]]:
        """The random samples, drawn sample by sample from ``default_rng(random_seed)``.

        Raising ``random.count`` keeps the earlier samples, so their runs keep their ids.

        Returns
        -------
        list of dict
            ``random_count`` dicts parameter -> value; one empty dict without ``[random]``.
        """
        if not self.random:
            return [{}]
        rng = np.random.default_rng(self.random_seed)
        return [
            {name: _draw(rng, dist, args) for name, (dist, args) in self.random.items()}
            for _ in range(self.random_count)
        ]

    def points(self) -> list[dict[str, Any]]:
        """Every run's parameters: grid points x random samples.

        Returns
        -------
        list of dict
            Parameter -> value per run, in sweep order: the grid's cartesian product (last
            key fastest), each point combined with every random sample.
        """
        keys = list(self.grid)
        grid = [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(self.grid[k] for k in keys))
        ]
        samples = self.samples()
        return [{**g, **s} for g in grid for s in samples]

    def runs(self) -> list[RunSpec]:
        """The sweep's runs, in order, with deterministic ids (see the module docstring).

        Returns
        -------
        list of RunSpec
            One per entry of :meth:`points`.
        """
        out = []
        config = str(self.config_path) if self.config_path else None
        for index, params in enumerate(self.points()):
            written = {**self.base, **params}
            settings = self._resolve_paths(written)
            out.append(
                RunSpec(
                    run_id(self.kind, written, self.metrics),
                    index,
                    self.kind,
                    params,
                    settings,
                    self.metrics,
                    config,
                )
            )
        return out

    def _resolve_paths(self, settings: dict[str, Any]) -> dict[str, Any]:
        """Robot TOML paths of a calibration run, relative to the sweep file, made absolute
        (ids are computed from the settings as written, so moving a study keeps its ids)."""
        if self.kind != "calibration":
            return settings
        out = dict(settings)
        for key in ("robot", "true_robot"):
            v = out[key]
            if v.lower().endswith(".toml") and not Path(v).is_absolute():
                out[key] = str((self.path.parent / v).resolve())
        return out


def run_id(kind: str, settings: dict[str, Any], metrics: tuple[Metric, ...] = ()) -> str:
    """The id of a run: 16 hex digits of SHA-256 over the canonical JSON of its definition.

    Parameters
    ----------
    kind : str
        The run kind.
    settings : dict
        The settings as written in the sweep file (base with the run's parameters applied,
        paths not resolved, so a study moved elsewhere keeps its ids).
    metrics : tuple of Metric, optional
        The co-simulation metrics (a changed metric is another run).

    Returns
    -------
    str
        16 lowercase hex digits; equal for equal inputs in any process.
    """
    blob = json.dumps(
        {"kind": kind, "settings": settings, "metrics": [m.to_dict() for m in metrics]},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:16]


def _draw(rng: np.random.Generator, dist: str, args: Any) -> Any:
    if dist == "uniform":
        return float(rng.uniform(args[0], args[1]))
    if dist == "loguniform":
        return float(math.exp(rng.uniform(math.log(args[0]), math.log(args[1]))))
    if dist == "normal":
        return float(rng.normal(args[0], args[1]))
    if dist == "integers":
        return int(rng.integers(args[0], args[1], endpoint=True))
    return args[int(rng.integers(0, len(args)))]  # choice


# ---- loading and checking ----------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _type_name(t: type) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true/false"}[t]


def _check_value(kind: str, name: str, value: Any, key: str, p: Problems) -> Any:
    """Check one value for setting ``name`` of ``kind``; returns it normalised (or None)."""
    if kind == "cosim" and name not in COSIM_SETTINGS:
        ok = (
            _is_number(value)
            or isinstance(value, bool | str)
            or (
                isinstance(value, list)
                and value
                and all(_is_number(x) or isinstance(x, bool | str) for x in value)
            )
        )
        if not ok:
            p.error(
                key,
                f"expected a number, true/false, a string or a non-empty list of them "
                f"for '{name}', got {value!r:.60}",
            )
            return None
        return value
    s = SETTINGS[kind][name]
    if s.type is float and _is_number(value):
        value = float(value)
    elif s.type is int and isinstance(value, float) and value.is_integer():
        value = int(value)
    if not (isinstance(value, s.type) and not (s.type is not bool and isinstance(value, bool))):
        p.error(key, f"'{name}' ({s.doc}): expected {_type_name(s.type)}, got {value!r:.60}")
        return None
    if s.choices and value not in s.choices:
        p.error(key, f"'{name}': expected one of {', '.join(map(repr, s.choices))}, got {value!r}")
        return None
    if s.check is not None and not s.check(value):
        p.error(key, f"'{name}' ({s.doc}): value {value!r} is out of range")
        return None
    return value


def _check_name(kind: str, name: str, key: str, p: Problems, instances: set[str] | None) -> bool:
    known = SETTINGS[kind]
    if name in known:
        return True
    if kind == "cosim":
        m = REF_RE.match(name)
        if m is None:
            p.error(
                key,
                f"'{name}': expected an FMU variable 'instance.variable' or one of "
                f"{', '.join(k for k in known if k != 'config')}",
            )
            return False
        if instances is not None and m.group(1) not in instances:
            p.error(
                key,
                f"'{name}': the base config has no instance '{m.group(1)}'"
                f"{suggest(m.group(1), instances)}",
            )
            return False
        return True
    p.error(
        key,
        f"unknown {kind} parameter '{name}'{suggest(name, known)}; expected one of "
        f"{', '.join(known)}",
    )
    return False


def _table(data: dict, name: str, p: Problems) -> dict:
    t = data.get(name, {})
    if not isinstance(t, dict):
        p.error(name, f"expected a table [{name}], got {type(t).__name__}")
        return {}
    return t


def _cosim_instances(path: Path, p: Problems, key: str) -> set[str] | None:
    """Instance names of the base co-simulation config (None when it cannot be read)."""
    if not path.is_file():
        p.error(key, f"config file not found: {path}")
        return None
    if path.suffix.lower() in (".ssp", ".ssd"):
        return None  # checked per run by cosim.config.validate
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        p.error(key, f"cannot read the config {path.name}: {e}")
        return None
    inst = data.get("instances")
    return set(inst) if isinstance(inst, dict) else set()


def _load_random(t: dict, kind: str, p: Problems, instances) -> tuple[int, int, dict]:
    for k in t:
        if k not in ("count", "seed", "parameters"):
            p.error(
                f"random.{k}",
                f"unknown key; expected count, seed, parameters"
                f"{suggest(k, ['count', 'seed', 'parameters'])}",
            )
    count, seed = t.get("count"), t.get("seed", 0)
    if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
        p.error("random.count", f"expected a positive integer number of samples, got {count!r}")
        count = 0
    if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
        p.error("random.seed", f"expected a non-negative integer seed, got {seed!r}")
        seed = 0
    params = t.get("parameters", {})
    if not isinstance(params, dict) or not params:
        p.error("random.parameters", "expected a table of parameter = { distribution = [...] }")
        return count, seed, {}
    out = {}
    for name, spec in params.items():
        key = f"random.parameters.{name}"
        if not _check_name(kind, name, key, p, instances):
            continue
        if not (isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in DISTRIBUTIONS):
            p.error(
                key,
                f"expected one distribution, {{ uniform = [lo, hi] }} or loguniform, "
                f"normal = [mean, sd], integers = [lo, hi], choice = [...]; got "
                f"{spec!r:.80}",
            )
            continue
        dist, args = next(iter(spec.items()))
        dkey = f"{key}.{dist}"
        setting = SETTINGS[kind].get(name)
        if setting is not None and setting.type is int and dist not in ("integers", "choice"):
            p.error(dkey, f"'{name}' is an integer: use integers = [lo, hi] or choice = [...]")
            continue
        if setting is not None and setting.type is str and dist != "choice":
            p.error(dkey, f"'{name}' is a string: use choice = [...]")
            continue
        if dist == "choice":
            if not isinstance(args, list) or not args:
                p.error(dkey, "expected a non-empty list of values")
                continue
            vals = [_check_value(kind, name, v, f"{dkey}[{i}]", p) for i, v in enumerate(args)]
            if any(v is None for v in vals):
                continue
            out[name] = (dist, vals)
            continue
        if not (isinstance(args, list) and len(args) == 2 and all(map(_is_number, args))):
            p.error(dkey, f"expected two numbers, got {args!r:.60}")
            continue
        lo, hi = args
        if dist == "integers" and not all(float(a).is_integer() for a in args):
            p.error(dkey, f"expected two integers, got {args!r}")
            continue
        if dist == "normal" and hi <= 0:
            p.error(dkey, f"expected [mean, standard deviation > 0], got {args!r}")
            continue
        if dist != "normal" and hi < lo:
            p.error(dkey, f"expected [low, high] with low <= high, got {args!r}")
            continue
        if dist == "loguniform" and lo <= 0:
            p.error(dkey, f"expected 0 < low <= high, got {args!r}")
            continue
        if dist in ("uniform", "loguniform", "integers"):  # the ends must be valid values
            if dist == "integers":
                lo, hi = int(lo), int(hi)
            if any(_check_value(kind, name, v, dkey, p) is None for v in (lo, hi)):
                continue
        out[name] = (dist, [lo, hi])
    return count, seed, out


def _load_metrics(t: dict, kind: str, p: Problems, instances) -> tuple[Metric, ...]:
    if t and kind != "cosim":
        p.error(
            "metrics",
            f'[metrics] is for kind = "cosim"; {kind} runs have fixed metrics (docs/sweeps.md)',
        )
        return ()
    out = []
    for name, spec in t.items():
        key = f"metrics.{name}"
        if not isinstance(spec, dict):
            p.error(key, 'expected { of = "inst.var" (or ["a.x", "b.x"]), stat = ... }')
            continue
        for k in spec:
            if k not in ("of", "stat"):
                p.error(f"{key}.{k}", f"unknown key; expected of, stat{suggest(k, ['of', 'stat'])}")
        of = spec.get("of")
        refs = [of] if isinstance(of, str) else of
        if not (
            isinstance(refs, list)
            and len(refs) in (1, 2)
            and all(isinstance(r, str) and REF_RE.match(r) for r in refs)
        ):
            p.error(
                f"{key}.of", f'expected "inst.var" or ["inst.a", "inst.b"] (a - b), got {of!r:.60}'
            )
            continue
        bad = [r for r in refs if instances is not None and r.split(".")[0] not in instances]
        if bad:
            p.error(
                f"{key}.of", f"'{bad[0]}': the base config has no instance '{bad[0].split('.')[0]}'"
            )
            continue
        stat = spec.get("stat", "final")
        if stat not in STATS:
            p.error(f"{key}.stat", f"expected one of {', '.join(STATS)}, got {stat!r}")
            continue
        out.append(Metric(name, tuple(refs), stat))
    return tuple(out)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep TOML (schema in ``docs/sweeps.md``).

    Parameters
    ----------
    path : str or Path
        The sweep file.

    Returns
    -------
    SweepSpec
        The checked sweep.

    Raises
    ------
    cosim.common.problems.ConfigError
        Listing every problem at once, each naming the file and the key (unknown keys with a
        suggestion, wrong types, values out of range, a base config that is missing or has no
        such instance); also when the file cannot be read or is not valid TOML.
    """
    path = Path(path)
    p = Problems(path.name)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        p.error("", f"cannot read the sweep file: {e}")
        p.raise_if_errors()
    except tomllib.TOMLDecodeError as e:
        p.error("", f"not valid TOML: {e}")
        p.raise_if_errors()
    for k in data:
        if k not in TOP_KEYS:
            p.error(k, f"unknown key; expected {', '.join(TOP_KEYS)}{suggest(k, TOP_KEYS)}")
    sweep = _table(data, "sweep", p)
    for k in sweep:
        if k not in ("kind", "name"):
            p.error(f"sweep.{k}", f"unknown key; expected kind, name{suggest(k, ['kind', 'name'])}")
    kind = sweep.get("kind")
    if kind not in KINDS:
        p.error("sweep.kind", f"expected one of {', '.join(map(repr, KINDS))}, got {kind!r}")
        p.raise_if_errors()
    name = sweep.get("name", path.stem)
    if not isinstance(name, str) or not name:
        p.error("sweep.name", f"expected a non-empty string, got {name!r}")
        name = path.stem
    base_t = _table(data, "base", p)
    instances = None
    base: dict[str, Any] = {}
    if kind == "cosim":
        cfg = base_t.get("config")
        if not isinstance(cfg, str) or not cfg:
            p.error(
                "base.config",
                'required for kind = "cosim": the co-simulation config '
                "file (relative to the sweep file)",
            )
        else:
            instances = _cosim_instances((path.parent / cfg).resolve(), p, "base.config")
    else:
        base = {k: s.default for k, s in SETTINGS[kind].items()}
    for k, v in base_t.items():
        key = f"base.{k}"
        if _check_name(kind, k, key, p, instances):
            v = _check_value(kind, k, v, key, p)
            if v is not None:
                base[k] = v
    grid: dict[str, list] = {}
    for k, values in _table(data, "grid", p).items():
        key = f"grid.{k}"
        if not _check_name(kind, k, key, p, instances):
            continue
        if k == "config":
            p.error(key, "the base config cannot be swept; write one sweep per config")
            continue
        if not isinstance(values, list) or not values:
            p.error(key, f"expected a non-empty list of values, got {values!r:.60}")
            continue
        checked = [_check_value(kind, k, v, f"{key}[{i}]", p) for i, v in enumerate(values)]
        if all(v is not None for v in checked):
            grid[k] = checked
    count, seed, random = 0, 0, {}
    if "random" in data:
        count, seed, random = _load_random(_table(data, "random", p), kind, p, instances)
        if "config" in random:
            p.error("random.parameters.config", "the base config cannot be swept")
    for k in set(grid) & set(random):
        p.error(f"random.parameters.{k}", f"'{k}' is also in [grid]; sweep it in one of them")
    metrics = _load_metrics(_table(data, "metrics", p), kind, p, instances)
    p.raise_if_errors()
    return SweepSpec(path.resolve(), name, kind, base, grid, count, seed, random, metrics)

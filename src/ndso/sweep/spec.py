"""Sweep files: a base experiment and what varies (seeds, a grid, a random sample)."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass

import numpy as np

from .._validate import file_name
from ..config.build import DEFAULT_SOLVER, shipped_ids, shipped_path
from ..config.loader import Located, load_yaml, located_error
from ..config.schema import SECTIONS, validate_experiment, validate_sections
from ..exceptions import ConfigError

__all__ = ["SweepSpec", "load_sweep", "PARAMS", "apply_params", "run_id", "parse_override", "replay_command"]

#: parameter → (where it goes, kind); "scheme.*" and "solver.*" set those keys of the experiment
PARAMS = {
    "alpha": ("scheme", float), "beta": ("scheme", float), "rho_p": ("scheme", float),
    "rho_v": ("scheme", float), "lambda_v": ("scheme", float), "lambda_p": ("scheme", float),
    "gamma": ("solver", float), "solver": ("solver", str),
    "path_scale": ("path", float), "duration": ("path", float),
}  # fmt: skip
SWEEP_KEYS = ("sweep", "base", "description", "seeds", "grid", "random", "batch")
#: most runs one sweep file may describe (grid × random sample × seeds), checked before listing them
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its name, the base experiment document and the list of runs."""

    name: str
    base: dict
    runs: tuple[tuple[dict, int | None], ...]  # (params, seed) per run
    hash: str
    source: str
    base_ref: str = ""  # what ``ndso run`` takes to run the base alone: a shipped id or an absolute path
    batch: int | None = None  # runs per Dask task (None: chosen by the runner); not part of the hash

    def tasks(self) -> list[tuple[str, dict, int | None]]:
        """(run id, parameters, seed) of every run of the sweep, in order."""
        return [(run_id(p, s), p, s) for p, s in self.runs]


def run_id(params: dict, seed: int | None) -> str:
    """A stable id of one run: the hash of its parameters and seed (so reruns find it)."""
    text = json.dumps({"params": params, "seed": seed}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _values(node: Located, name: str) -> list:
    kind = PARAMS[name][1]
    if not isinstance(node.value, list) or not node.value:
        raise located_error(node, f"grid.{name} must be a non-empty list of values")
    out = []
    for v in node.value:
        if kind is float and (isinstance(v.value, bool) or not isinstance(v.value, int | float)):
            raise located_error(v, f"grid.{name} values must be numbers, got {v.value!r}")
        if kind is str and not isinstance(v.value, str):
            raise located_error(v, f"grid.{name} values must be names, got {v.value!r}")
        out.append(kind(v.value))
    return out


def _check_param(node: Located, name: str, where: str) -> None:
    if name not in PARAMS:
        raise located_error(node, f"unknown parameter {name!r} in {where}; valid: {', '.join(PARAMS)}")


def _refusal(base: dict, name: str, value) -> str | None:
    """Why the base experiment cannot take ``value`` for parameter ``name`` alone, or None if it can.

    ``value`` is applied as a run applies it (:func:`apply_params`) and the sections a parameter
    changes are checked by the experiment schema (:func:`ndso.config.schema.validate_sections`);
    nothing is built. The schema checks each key alone and each parameter writes its own keys, so
    a value refused here fails in every run that has it. The reason has no file or line.
    """
    try:
        validate_sections(apply_params(base, {name: value}, None), SECTIONS, "<value>", 0)
    except ConfigError as exc:
        return str(exc).removeprefix("<value>:0: ")
    return None


def _check_values(base: dict, name: str, nodes: list[Located], what: str) -> None:
    """Refuse, at its line, a value no run of the sweep can take (:func:`_refusal`); each distinct value once."""
    kind = PARAMS[name][1]
    seen: set = set()
    for node in nodes:
        value = kind(node.value)
        if value in seen:
            continue
        seen.add(value)
        reason = _refusal(base, name, value)
        if reason is not None:
            raise located_error(node, f"{what} {node.value!r} is invalid: {reason}")


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep file; the base experiment is a shipped id or a path next to it.

    Nothing is built or run: every refusal is a :class:`ConfigError` naming the sweep file's line.
    A grid value or random bound the base experiment cannot take (``alpha: -2``: ``scheme.alpha``
    must be positive) is refused at its line (see :func:`_check_values`); values wrong only in
    combination, or only once built (a path out of reach), are the runs' error rows.
    """
    name = os.fspath(path)
    if not os.path.exists(name) and name in shipped_ids():
        raise ConfigError(f"{name!r} is an experiment id, not a sweep file: run it with `ndso run {name}`, or "
                          f'sweep it from a file with `base: "{name}"`')  # fmt: skip
    root = load_yaml(path)
    if not isinstance(root.value, dict):
        raise located_error(root, "a sweep file must be a mapping")
    top = root.value
    if "sweep" not in top and "id" in top and "paths" in top:
        raise located_error(root, "this is an experiment file (it has 'id' and 'paths'), not a sweep: run it with "
                                  f"`ndso run {os.fspath(path)}`")  # fmt: skip
    for k, v in top.items():
        if k not in SWEEP_KEYS:
            raise located_error(v, f"unknown key {k!r} in the sweep; valid: {', '.join(SWEEP_KEYS)}")
    for k in ("sweep", "base"):
        if k not in top or not isinstance(top[k].value, str):
            raise located_error(root, f"the sweep needs {k!r} (a name)")
    try:
        file_name("the sweep's name", top["sweep"].value)
    except ConfigError as exc:
        raise located_error(top["sweep"], str(exc)) from None
    base_ref = top["base"].value
    candidate = os.path.join(os.path.dirname(os.fspath(path)), base_ref)
    try:
        base_file = candidate if os.path.exists(candidate) else shipped_path(base_ref)
    except ConfigError as exc:
        raise located_error(top["base"], str(exc)) from None
    base = validate_experiment(load_yaml(base_file))
    seeds: list[int | None] = [None]
    if "seeds" in top:
        sd = top["seeds"].value
        if not isinstance(sd, dict) or set(sd) - {"start", "count"} or "count" not in sd:
            raise located_error(top["seeds"], "seeds must be {start: N, count: M}")
        start, count = sd.get("start", Located(0, "", 0)).value, sd["count"].value
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in (start, count)) or count < 1:
            raise located_error(top["seeds"], "seeds.start must be >= 0 and seeds.count >= 1 (integers)")
        if count > MAX_RUNS:
            raise located_error(top["seeds"], f"seeds.count {count} is above the ceiling of {MAX_RUNS:,} runs")
        seeds = list(range(start, start + count))
    combos: list[dict] = [{}]
    if "grid" in top:
        g = top["grid"]
        if not isinstance(g.value, dict) or not g.value:
            raise located_error(
                g, f"grid must map parameters to lists of values; valid parameters: {', '.join(PARAMS)}"
            )
        names = list(g.value)
        for n in names:
            _check_param(g.value[n], n, "grid")
        lists = [_values(g.value[n], n) for n in names]
        for n in names:
            _check_values(base, n, g.value[n].value, f"grid.{n} value")
        if math.prod(len(v) for v in lists) * len(seeds) > MAX_RUNS:
            raise located_error(g, f"the grid gives more than the ceiling of {MAX_RUNS:,} runs")
        combos = [dict(zip(names, vals, strict=True)) for vals in itertools.product(*lists)]
    if "random" in top:
        r = top["random"]
        if not isinstance(r.value, dict) or "count" not in r.value or "params" not in r.value:
            raise located_error(r, "random needs count, params: {name: [low, high]} and optionally seed")
        count = r.value["count"].value
        if not isinstance(count, int) or isinstance(count, bool) or count < 1:
            raise located_error(r.value["count"], "random.count must be a positive integer")
        if count * len(combos) * len(seeds) > MAX_RUNS:
            raise located_error(r.value["count"], f"the sweep gives more than the ceiling of {MAX_RUNS:,} runs")
        seed = r.value["seed"].value if "seed" in r.value else 0
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise located_error(r.value["seed"], f"random.seed must be an integer >= 0, got {seed!r}")
        unknown = set(r.value) - {"count", "params", "seed"}
        if unknown:
            raise located_error(r, f"unknown key {sorted(unknown)[0]!r} in random; valid: count, params, seed")
        rng = np.random.default_rng(seed)
        ranges = {}
        if not isinstance(r.value["params"].value, dict) or not r.value["params"].value:
            raise located_error(r.value["params"], "random.params must map parameters to [low, high]")
        for n, node in r.value["params"].value.items():
            _check_param(node, n, "random.params")
            bounds = node.value if isinstance(node.value, list) else []
            lohi = [v.value for v in bounds]
            numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in lohi)
            if PARAMS[n][1] is not float or len(lohi) != 2 or not numbers or not lohi[0] < lohi[1]:
                raise located_error(node, f"random.params.{n} must be [low, high] with low < high (numbers)")
            # the schema's ranges are intervals: both ends pass, so does every value between them
            _check_values(base, n, bounds, f"random.params.{n} bound")
            ranges[n] = lohi
        sample = [{n: float(rng.uniform(lo, hi)) for n, (lo, hi) in ranges.items()} for _ in range(count)]
        combos = [{**c, **s} for c in combos for s in sample]
    if "grid" not in top and "random" not in top and "seeds" not in top:
        raise located_error(root, "the sweep varies nothing: give seeds, a grid or a random sample")
    batch = None
    if "batch" in top:
        batch = top["batch"].value
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise located_error(top["batch"], f"batch must be a positive integer (runs per Dask task), got {batch!r}")
    runs = tuple((c, s) for c in combos for s in seeds)
    _check_solvers(top, base, runs)
    h = hashlib.sha256(json.dumps({"base": _plain(base), "runs": runs}, sort_keys=True).encode()).hexdigest()[:16]
    ref = os.path.abspath(candidate) if os.path.exists(candidate) else base_ref
    return SweepSpec(top["sweep"].value, base, runs, h, os.fspath(path), ref, batch)


def _check_solvers(top: dict, base: dict, runs) -> None:
    """Every solver the sweep uses exists; seeds go only to a solver that draws random numbers."""
    from ..solvers.registry import solver_option_names

    base_solver = base.get("solver", {}).get("name", "lvi-pdnn")
    for params, seed in runs:
        name = params.get("solver", base_solver)
        node = top["grid"] if "solver" in params and "grid" in top else top.get("seeds", top["base"])
        try:
            takes = solver_option_names(name)
        except ConfigError as exc:
            raise located_error(node, str(exc)) from None
        if seed is not None and "seed" not in takes:
            raise located_error(
                top["seeds"], f"seeds vary the random draw of a solver, but the runs use solver {name!r}, which "
                "has no randomness; sweep a grid instead, or use lvi-pdnn-perturbed",
            )


def parse_override(text: str) -> tuple[str, object]:
    """``name=value`` of ``ndso run --set`` (a sweep parameter, see :data:`PARAMS`) → (name, value)."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or name not in PARAMS:
        raise ConfigError(f"--set takes NAME=VALUE with NAME one of {', '.join(PARAMS)}; got {text!r}")
    kind = PARAMS[name][1]
    if kind is str:
        return name, raw.strip()
    try:
        return name, float(raw)
    except ValueError:
        raise ConfigError(f"--set {name} needs a number, got {raw!r}") from None


def check_overrides(base: dict, params: dict, seed: int | None) -> None:
    """Refuse ``ndso run --set``/``--seed`` values the experiment cannot take, naming the option.

    Each value alone must be one the validated document ``base`` can take (:func:`_refusal`), and
    a seed one the solver takes (the registry's own check). Nothing is built. The message names
    the command-line option, not the experiment file, where the value came from.
    """
    from ..solvers.registry import check_solver_options

    for name, value in params.items():
        reason = _refusal(base, name, value)
        if reason is not None:
            shown = f"{value:g}" if isinstance(value, float) else value
            raise ConfigError(f"--set {name}={shown}: {reason}")
    if seed is not None:
        solver = params.get("solver", base.get("solver", {}).get("name", DEFAULT_SOLVER))
        try:
            check_solver_options(solver, {"seed": seed})
        except ConfigError as exc:
            raise ConfigError(f"--seed {seed}: {exc}") from None


def replay_command(base_ref: str, params: dict, seed: int | None) -> str:
    """The ``ndso run`` command line that repeats one run of a sweep alone."""
    import shlex

    parts = ["ndso", "run", shlex.quote(base_ref or "<base experiment>")]
    if seed is not None:
        parts += ["--seed", str(int(seed))]
    for k in sorted(params):
        v = params[k]
        parts += ["--set", shlex.quote(f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}")]
    return " ".join(parts)


def _plain(spec: dict) -> dict:
    return {k: v for k, v in spec.items() if not k.startswith("_")}


def _drop_foreign_options(spec: dict, solver: str, params: dict, seed: int | None) -> None:
    """A swept solver replaces the base's: the base's options the new solver does not take go
    (an option the sweep itself sets stays, and is refused by the build if it does not fit).
    """
    from ..solvers.registry import solver_option_names

    takes = solver_option_names(solver)
    for key in [k for k in spec["solver"] if k != "name" and k not in takes and k not in params]:
        del spec["solver"][key]
    if "seed" in spec and "seed" not in takes and seed is None:
        del spec["seed"]


def _check_path_scale(value) -> None:
    """Refuse a ``path_scale`` that is not a finite number > 0, whatever the paths are.

    ``path_scale`` is a dimensionless factor on every base path's size (a shape's ``radius`` or
    ``height`` [m], a waypoint path's points [m] relative to the arm's start): 0 would ask for a
    path of zero size, which every arm "tracks" perfectly, and a negative factor for a mirrored one.
    """
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise ConfigError(
            f"path_scale must be a finite number > 0 (a factor on the base paths' sizes), got {value!r}"
        )


def apply_params(base: dict, params: dict, seed: int | None) -> dict:
    """The base experiment document with the run's parameters and seed applied.

    ``path_scale`` multiplies the base paths' sizes [m] (it must be a finite number > 0, for
    every kind of path: :class:`~ndso.exceptions.ConfigError` otherwise); ``duration`` [s] sets
    the paths' and the simulation's durations (an orientation path's times are scaled with its
    position path's); the others set the scheme's or solver's key.
    """
    spec = copy.deepcopy(base)
    spec.setdefault("scheme", {})
    spec.setdefault("solver", {})
    spec.setdefault("simulation", {})
    for name, value in params.items():
        where = PARAMS[name][0]
        if where == "scheme":
            spec["scheme"][name] = value
        elif name == "solver":
            spec["solver"]["name"] = value
            _drop_foreign_options(spec, value, params, seed)
        elif where == "solver":
            spec["solver"][name] = value
        elif name == "path_scale":
            _check_path_scale(value)
            for p in spec["paths"].values():
                for key in ("radius", "height"):
                    if key in p:
                        p[key] *= value
                if "waypoints" in p:
                    p["waypoints"] = [[value * c for c in pt] for pt in p["waypoints"]]
                if "shape" in p and not any(k in p for k in ("radius", "height")):
                    raise ConfigError("path_scale needs the base path's radius or height given explicitly")
        elif name == "duration":
            for p in spec["paths"].values():
                old = None
                if "duration" in p:
                    old, p["duration"] = p["duration"], value
                if "durations" in p:
                    old = sum(p["durations"])
                    p["durations"] = [v * value / old for v in p["durations"]]
                turns = p.get("orientation")
                if old and isinstance(turns, dict) and "times" in turns:  # the turns keep their share of the path
                    turns["times"] = [t * value / old for t in turns["times"]]
            spec["simulation"]["duration"] = value
    if seed is not None:
        spec["seed"] = seed  # used by the perturbed network (62); other solvers are deterministic
    return spec

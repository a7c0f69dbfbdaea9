"""The model: a simulator configuration plus enabled effects, run at measured conditions and
observed the way the lab observes its craft.

A model file (``ModelSpec``, YAML):

    base: run_rft                 # run configuration: terrain backend, materials, craft, drive chain
    overrides: {rft.interval_s: 0.004}   # dotted fields of it
    duration_s: 1.5               # per run at Earth gravity (x sqrt(g_earth / g) elsewhere)
    mocap: {noise_std_m: 2.0e-4}  # the instrument (mocap.MocapParams)
    effects: {tether_drag: {force_n: 0.4}}   # enabled effects and their values
    plugins: [my_lab.effects:CableWear]      # user effects, module:Class
    seeds: 1                      # repeats per condition (the DEM bed's and the mocap noise's seed)

A prediction at a condition is one run per seed (``runs.run``, the paper's protocol), then
the lab's measurement of it: the true marker positions through the mocap camera model (jitter,
dropouts, latency; ``mocap.MocapCamera``), the integer encoder ticks and the screw power, into
the same trial analysis as a recording (``analysis.trial.analyze_trial``), with the encoder
counts per revolution the host believes in. So an instrument effect acts where it acts on the
real craft. Runs are cached by the content hash of everything that defines them.
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from ..config import Params, load
from ..errors import ConfigError
from ..sim.mocap import MocapParams
from .effects import Effect, Registry
from .measurements import condition_label

log = logging.getLogger(__name__)


class ModelSpec(Params):
    base: str = "run_rft"
    overrides: dict[str, Any] = Field(default_factory=dict)
    duration_s: float | None = Field(default=None, gt=0.0, le=600.0)
    scale_duration_with_gravity: bool = True
    mocap: MocapParams = Field(default_factory=MocapParams)
    effects: dict[str, dict[str, float]] = Field(default_factory=dict)
    plugins: list[str] = Field(default_factory=list)
    seeds: int = Field(default=1, ge=1, le=100)


def load_model_spec(path) -> ModelSpec:
    return load(ModelSpec, path)


@dataclass(frozen=True)
class Model:
    """A resolved model (module doc): ``effects`` maps each enabled effect to its full
    parameter set. Immutable: ``with_effects`` makes a new version."""

    spec: ModelSpec
    registry: Registry
    effects: dict[str, dict[str, float]] = field(default_factory=dict)

    @classmethod
    def from_spec(cls, spec: ModelSpec, registry: Registry | None = None) -> "Model":
        registry = registry or Registry()
        for path in spec.plugins:
            registry.load(path)
        base = cls(spec, registry)
        return base.with_effects(spec.effects)

    @property
    def base_config(self):
        return _base_config(self.spec.base, json.dumps(self.spec.overrides, sort_keys=True))

    @property
    def backend(self) -> str:
        return self.base_config.terrain

    @property
    def stochastic(self) -> bool:
        """Whether a run depends on its seed beyond the instrument's noise: the DEM's bed is
        settled from random grains (its seed); the RFT terrain is deterministic."""
        return self.backend == "dem"

    def with_effects(self, effects: dict[str, dict]) -> "Model":
        """This model with ``effects`` set (added, or their values replaced); an effect at
        all-off values is dropped (it is the model without it)."""
        merged = {k: dict(v) for k, v in self.effects.items()}
        for name, values in effects.items():
            cls = self.registry[name]
            if self.backend not in cls.backends:
                raise ConfigError(f"effects.{name}: not available on terrain {self.backend!r} "
                                  f"(only {sorted(cls.backends)})")
            full = cls.check_values({**merged.get(name, {}), **values})
            if cls.is_off(full):
                merged.pop(name, None)
            else:
                merged[name] = full
        return Model(self.spec, self.registry, merged)

    def label(self) -> str:
        if not self.effects:
            return "baseline"
        return " + ".join(f"{n}(" + ", ".join(f"{k}={v:.4g}" for k, v in vals.items()) + ")"
                          for n, vals in self.effects.items())

    def duration_s(self, gravity_m_s2: float) -> float:
        from ..sim.conditions import scaled_duration_s

        d = self.spec.duration_s or self.base_config.run.duration_s
        return scaled_duration_s(d, gravity_m_s2) if self.spec.scale_duration_with_gravity else d

    def configured(self, levels: dict, seed: int, edit=None, noisy: bool = False) -> tuple[Any, dict]:
        """The run configuration (``runs.RunConfig``) at factor ``levels`` (``sim.conditions.
        config_at``) and bed ``seed`` with every effect's ``configure`` applied, and the
        instrument's settings (a ``MocapParams`` dump; ``noisy``: with its jitter and dropouts).
        ``edit(data)``: a further change of the resolved data (``task``)."""
        from ..sim.conditions import config_at

        mocap = self.spec.mocap.model_dump(mode="json") | {"seed": seed}
        if not noisy:
            mocap |= {"noise_std_m": 0.0, "dropout_probability": 0.0}
        holder = {}

        def configure(data):
            data["mocap"] = mocap
            for name, values in self.effects.items():
                self.registry[name]().configure(data, values)
            if edit is not None:
                edit(data)
            holder["mocap"] = data.pop("mocap")

        cfg = config_at(self.base_config, dict(levels), seed, edit=configure)
        return cfg, holder["mocap"]

    def task(self, condition: dict, seed: int, edit=None, noisy: bool = False,
             window: tuple[float, float] | None = None) -> dict:
        """Everything one run at ``condition`` needs, as plain data (for a worker process and
        for the cache key). ``edit(data)``: a further change of the resolved configuration
        (a twin experiment's trial-to-trial scatter). ``noisy``: the instrument with its jitter
        and dropouts (a measurement); without (the default), the expected measurement: a
        prediction carries the instrument's systematic behaviour (latency, rate, marker
        placement), not one draw of its noise, which the measurement's scatter accounts for.
        ``window``: the steady window (start, end) [s, the lab's marker stamps] to observe the
        run over (``analysis.trial.analyze_trial``: the lab's window of its trials at that
        condition, ``MeasurementSet.steady_windows``), moved by any latency the model's
        instrument has beyond the model file's; absent, the lab's criterion chooses it on the run."""
        cfg, mocap = self.configured(condition, seed, edit, noisy)
        loads = [(_class_path(cls), v) for n, v in self.effects.items()
                 if (cls := self.registry[n]).external_load is not Effect.external_load]
        task = dict(config=cfg.model_dump(mode="json"), mocap=MocapParams(**mocap).model_dump(mode="json"),
                    duration_s=round(self.duration_s(cfg.run.gravity_m_s2), 6),
                    host_counts_per_rev=self.base_config.craft.drive.host_cpr, loads=loads)
        if window is not None:  # only then: a free observation's cache key is as before
            # the lab's stamps carry the instrument's latency the model file states; a model whose
            # stamps are later (a latency effect) sees the lab's window later by as much, as the
            # criterion reading its stamps would have put it (the steady velocity stays blind)
            mp = MocapParams(**mocap)
            shift = mp.latency_s - self.spec.mocap.latency_s if mp.stamp == "receive" else 0.0
            task["steady_window_s"] = [float(window[0]) + shift, float(window[1]) + shift]
        return task


def _class_path(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


@lru_cache(maxsize=16)
def _base_config(base: str, overrides_json: str):
    """The model's run configuration: ``base`` with its dotted overrides (loaded once)."""
    from ..sim.conditions import config_at
    from ..sim.runs import load_run_config

    cfg = load_run_config(base)
    overrides = json.loads(overrides_json)
    return config_at(cfg, overrides) if overrides else cfg


def task_key(task: dict) -> str:
    """Content hash of a run's task and the code revision that runs it (a cached result of
    other code is not taken)."""
    from ..provenance import git_revision

    body = json.dumps({"task": task, "code": git_revision()}, sort_keys=True, separators=(",", ":"),
                      default=float)
    return hashlib.sha256(body.encode()).hexdigest()[:20]


# --------------------------------------------------------------------------- one run, observed

def simulate(task: dict) -> dict:
    """Run ``task`` (``Model.task``) and measure it as the lab does: the trial row of the
    analysis (velocity, power, screw rpm, steady window) plus ``wall_s``. Runs in a worker."""
    import importlib

    from ..analysis.recording import Recording, Series
    from ..analysis.trial import TrialConditions, analyze_trial, velocity_trace
    from ..craft.geometry import screw_preset
    from ..sim.mocap import MocapCamera
    from ..sim.runs import RunConfig, run

    t0 = time.perf_counter()
    cfg = RunConfig.model_validate(task["config"])
    cfg = cfg.with_overrides(duration_s=task["duration_s"])
    effects = []
    for path, values in task["loads"]:
        module, _, qual = path.partition(":")
        obj = importlib.import_module(module)
        for part in qual.split("."):
            obj = getattr(obj, part)
        effects.append((obj(), values))

    def external_load(model):
        parts = [load for load in (e.external_load(v, model) for e, v in effects) if load is not None]
        if not parts:
            return None
        return lambda state, inertia: sum(p(state, inertia) for p in parts)

    result = run(cfg, progress=False, external_load=external_load if effects else None)
    s = result.series
    mocap = MocapParams(**task["mocap"])
    markers_world = s["markers_m"]
    x, q = s["position_m"], s["orientation"]
    from ..dem.integrate import quat_matrix

    camera = MocapCamera(mocap, (markers_world[0] - x[0]) @ quat_matrix(q[0]))  # the markers in the craft frame
    for t, m in zip(s["time_s"], markers_world):
        camera.capture(float(t), m)
    frames = camera.delivered(math.inf)
    markers = Series(np.array([f.stamp_s for f in frames]), np.array([f.markers_m for f in frames]))
    t = s["time_s"]
    rec = Recording(path=Path(f"<model {cfg.craft.screw} {cfg.run.rpm:g} rpm>"), markers=markers, pose=None,
                    encoders=Series(t, s["encoder_ticks"]), rpm_command=Series(t, s["rpm_setpoint"]),
                    ground_truth=None, screw_power=Series(t, s["screw_power_w"]))
    cond = TrialConditions(cfg.craft.screw, screw_preset(cfg.craft.screw).pitch_m, cfg.run.gravity_m_s2,
                           float(task["host_counts_per_rev"]), cfg.run.rpm)
    window = task.get("steady_window_s")  # in the marker stamps' clock, as the lab's rows give it
    row = analyze_trial(rec, cond, cfg.run.steady, window=tuple(window) if window else None)
    trace_t, trace_v = velocity_trace(rec, cfg.run.rpm, cfg.run.steady)
    row.update(trace_t_s=np.round(trace_t, 4).tolist(), trace_velocity_m_s=trace_v.tolist(),true_com_velocity_m_s=result.summary["steady_velocity_m_s"],
               pitch_angle_end_rad=result.summary["pitch_angle_end_rad"], wall_s=time.perf_counter() - t0)
    return {k: (v if not isinstance(v, (np.floating, np.integer)) else v.item()) for k, v in row.items()
            if k != "file"}


def mean_trace(rows: list[dict]) -> tuple[np.ndarray, np.ndarray] | None:
    """The mean velocity trace of runs or trials (``trace_t_s``, ``trace_velocity_m_s``) on the
    times they share, or None if a row has none."""
    traces = [(np.asarray(r.get("trace_t_s") or []), np.asarray(r.get("trace_velocity_m_s") or [])) for r in rows]
    if not traces or any(len(t) < 2 for t, _ in traces):
        return None
    lo, hi = max(t[0] for t, _ in traces), min(t[-1] for t, _ in traces)
    grid = traces[0][0][(traces[0][0] >= lo - 1e-9) & (traces[0][0] <= hi + 1e-9)]
    if len(grid) < 2:
        return None
    return grid, np.mean([np.interp(grid, t, v) for t, v in traces], axis=0)


# --------------------------------------------------------------------------- predictions

def predict_with(predictor, model: Model, conditions: list[dict], outputs, windows=None) -> "Prediction":
    """``predictor.predict``, with the fixed steady ``windows`` only where there are some (a
    user's predictor need not take them)."""
    if windows is None:
        return predictor.predict(model, conditions, outputs)
    return predictor.predict(model, conditions, outputs, windows=windows)


@dataclass
class Prediction:
    """Per condition and output: mean over seeds, its standard error (0 with one seed), and
    the runs' rows."""

    conditions: list[dict]
    outputs: tuple[str, ...]
    mean: np.ndarray
    sem: np.ndarray
    rows: list[list[dict]]


class Predictor:
    """Runs models at conditions, each run once (cache in memory and, with ``cache_dir``, on
    disk by content hash). ``workers`` > 1: a process pool (spawned: RFT runs are single-
    threaded); ``client``: a Dask client (``client.map``) for a cluster. A predictor of other
    measurements (``studies.bulk.workflow``: bulk tests) keeps all of this and replaces
    ``run_task`` (a module-level function: workers import it) and ``tasks``."""

    run_task = staticmethod(simulate)

    def __init__(self, workers: int = 1, cache_dir: str | os.PathLike | None = None, client=None):
        self.workers = max(1, int(workers))
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.client = client
        self._memory: dict[str, dict] = {}
        self._pool: ProcessPoolExecutor | None = None
        self.runs_done = 0
        self.wall_s = 0.0

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _cached(self, key: str) -> dict | None:
        if key in self._memory:
            return self._memory[key]
        if self.cache_dir is not None:
            f = self.cache_dir / f"{key}.json"
            if f.is_file():
                try:
                    row = json.loads(f.read_text())
                except (OSError, json.JSONDecodeError):
                    return None  # a partial file is not a result
                self._memory[key] = row
                return row
        return None

    def _store(self, key: str, row: dict) -> None:
        self._memory[key] = row
        if self.cache_dir is not None:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
            tmp = self.cache_dir / f".{key}.{os.getpid()}.tmp"
            tmp.write_text(json.dumps(row, default=float))
            tmp.replace(self.cache_dir / f"{key}.json")

    def run_tasks(self, tasks: list[dict]) -> list[dict]:
        """Rows of ``tasks`` (cached ones are not run again)."""
        keys = [task_key(t) for t in tasks]
        todo = {}
        for k, t in zip(keys, tasks):
            if self._cached(k) is None and k not in todo:
                todo[k] = t
        if todo:
            t0 = time.perf_counter()
            for n, (k, row) in enumerate(self._simulated(todo), 1):
                self._store(k, row)  # as each finishes: a stopped prediction keeps its finished runs
                dt = time.perf_counter() - t0
                log.info("model: run %d of %d done, %.0f s, about %.0f s left (%d cached)", n, len(todo), dt,
                         dt / n * (len(todo) - n), len(tasks) - len(todo))
            self.runs_done += len(todo)
            self.wall_s += time.perf_counter() - t0
        return [self._cached(k) for k in keys]

    def _simulated(self, todo: dict[str, dict]):
        """(key, row) of each task of ``todo`` in the order they finish."""
        if self.client is not None:
            from distributed import as_completed as dask_completed

            futures = {self.client.submit(self.run_task, t, pure=False): k for k, t in todo.items()}
            for fut in dask_completed(futures):
                yield futures[fut], fut.result()
        elif self.workers > 1 and len(todo) > 1:
            if self._pool is None:
                self._pool = ProcessPoolExecutor(self.workers, mp_context=get_context("spawn"))
            futures = {self._pool.submit(self.run_task, t): k for k, t in todo.items()}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        else:
            for k, t in todo.items():
                yield k, self.run_task(t)

    def tasks(self, model: Model, conditions: list[dict], windows: list | None = None) -> list[dict]:
        """The runs of ``model`` at ``conditions``: one per seed, condition by condition."""
        return [model.task(c, s, window=None if windows is None else windows[i]) for i, c in enumerate(conditions)
                for s in range(model.spec.seeds)]

    def predict(self, model: Model, conditions: list[dict], outputs=("velocity_m_s", "power_w"),
                windows: list | None = None) -> Prediction:
        """``model`` at ``conditions``; ``windows``: per condition the steady window (start, end)
        [s] to observe its runs over, or None for the criterion's (``Model.task``)."""
        seeds = model.spec.seeds
        rows = self.run_tasks(self.tasks(model, conditions, windows))
        per = [rows[i * seeds:(i + 1) * seeds] for i in range(len(conditions))]
        mean = np.full((len(conditions), len(outputs)), np.nan)
        sem = np.zeros_like(mean)
        for i, rs in enumerate(per):
            for j, o in enumerate(outputs):
                if not any(o in r for r in rs):  # not an output of the runs there (another test's)
                    continue
                v = np.array([r.get(o, np.nan) for r in rs], float)
                if not np.all(np.isfinite(v)):
                    log.warning("model %s at %s: %s not finite in %d of %d runs (%s)", model.label(),
                                condition_label(conditions[i]), o, int((~np.isfinite(v)).sum()), len(v),
                                "; ".join(str(r.get("steady_note", "")) for r in rs))
                v = v[np.isfinite(v)]
                if len(v):
                    mean[i, j] = v.mean()
                    sem[i, j] = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else 0.0
        return Prediction(list(conditions), tuple(outputs), mean, sem, per)


"""``screw-vehicle-sim analyze``: recordings in, the campaign's table, summary and plots out.

Each recording (an MCAP file or a rosbag2 folder) is one trial; its conditions come from the
simulator's metadata or from the options (a real recording says nothing about its screw or
gravity: name them). Trials are read in parallel, one process per core.
"""
from __future__ import annotations

import json
import logging
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from ..config import validate
from .campaign import write_outputs
from .recording import TopicRoles, read_recording, topic_roles
from .steady import SteadyParams
from .trial import analyze_trial, conditions_from_recording

log = logging.getLogger(__name__)


def load_paper_reference() -> dict | None:
    """``shared/reference/paper_reference.yaml`` looked up from the working folder upwards."""
    import yaml

    for base in [Path.cwd(), *Path.cwd().parents]:
        for cand in (base / "shared" / "reference" / "paper_reference.yaml",
                     base / ".." / "shared" / "reference" / "paper_reference.yaml"):
            if cand.is_file():
                return yaml.safe_load(cand.read_text())
    return None


def steady_params_of(rec, steady: SteadyParams | None) -> SteadyParams:
    """The steady-state criterion: as given, else the one the simulator's run configuration
    names (a coarse bed needs a wider band), else the default."""
    if steady is not None:
        return steady
    cfg = rec.metadata.get("screw_vehicle_sim", {}).get("run_config")
    if cfg:
        return validate(SteadyParams, json.loads(cfg).get("run", {}).get("steady", {}), root="run.steady")
    return SteadyParams()


def analyze_one(path, mapping="sim_node", conditions: dict | None = None, steady: SteadyParams | None = None) -> dict:
    """One trial's row (``trial.analyze_trial``) from a recording."""
    rec = read_recording(path, mapping if isinstance(mapping, TopicRoles) else topic_roles(mapping))
    cond = conditions_from_recording(rec, **(conditions or {}))
    return analyze_trial(rec, cond, steady_params_of(rec, steady))


def _one(args):
    return analyze_one(*args)


def analyze_recordings(paths, out, mapping="sim_node", conditions: dict | None = None,
                       steady: SteadyParams | None = None, workers: int | None = None,
                       with_paper: bool = True) -> tuple[list[dict], dict]:
    """All trials' rows, written with the summary and plots into ``out``."""
    paths = [Path(p) for p in paths]
    roles = mapping if isinstance(mapping, TopicRoles) else topic_roles(mapping)  # fails here if unknown
    jobs = [(p, roles, conditions, steady) for p in paths]
    workers = min(workers or os.cpu_count() or 1, len(jobs))
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            rows = list(pool.map(_one, jobs, chunksize=max(1, len(jobs) // (4 * workers))))
    else:
        rows = [_one(j) for j in jobs]
    summary = write_outputs(rows, out, load_paper_reference() if with_paper else None)
    return rows, summary

"""One trial's figures, the lab's way (paper sections 2.1 and 3), from a ``Recording``.

- Trajectory: the markers' rigid-body pivot (``trajectory.rigid_track``), or the recorded
  rigid-body pose when no markers were recorded.
- Distance: along the trial's direction of travel (start to end, in the horizontal plane);
  lateral drift across it and vertical drift over the steady window; the sinkage, how far the
  tracked point went down from the trial's first frame to its last (the lab examined this
  "depth" and found it negligible, paper section 2.1).
- Steady window: ``steady.steady_state`` on the distance (window, criterion: its module doc),
  reported with the velocity = distance travelled / time over it and its standard error. A
  caller may fix the window (``window=(start, end)``: a model compared at nearby parameter
  values, so that its figures do not jump with the criterion's choice); every figure below
  is then taken over that window.
- Screw rpm: the slope of the encoder ticks over the steady window / counts per revolution.
- No-slip velocity = pitch x rev/s of the measured rpm (both screws' mean); travel ratio =
  actual / no-slip (the paper's "slip ratio", its Fig. 4 slope), slip = 1 - travel ratio.
- Power: the mean recorded mechanical power of both screws over the window, without the
  ripple of the thrust pulses (half-turns; ``ripple_free_mean``; simulation only).
- Ground truth (simulation only): the same velocity of the tracked point (the pivot, at its
  body-frame offset from the centre of mass fitted over the trial) and of the centre of mass;
  the true travel ratio from it and the true screw speeds.
  The two differ while the craft pitches or sinks: the markers ride 7 cm above the centre of
  mass, so a changing pitch moves them forward or back relative to it.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import yaml

from ..craft.geometry import screw_preset
from ..dem.params import GRAVITY_PRESETS_M_S2
from ..drive.motor import GearmotorParams
from .recording import Recording, RecordingError
from .steady import SteadyParams, steady_state, tilt_rad
from .trajectory import rigid_track


@dataclass(frozen=True)
class TrialConditions:
    screw: str  # P4 / P6 / P8, or a name for a lab design
    pitch_m: float
    gravity_m_s2: float
    counts_per_rev: float  # encoder counts per screw revolution
    rpm_setpoint: float = math.nan  # nominal; NaN: read from the recorded commands


def conditions_from_recording(rec: Recording, screw: str | None = None, pitch_m: float | None = None,
                              gravity: str | float | None = None, counts_per_rev: float | None = None,
                              rpm_setpoint: float | None = None) -> TrialConditions:
    """The trial's conditions: given values win, else the simulator's metadata (node parameters
    and run configuration), else defaults (P6, Earth, the default gearmotor's CPR)."""
    meta = rec.metadata.get("screw_vehicle_sim", {})
    node = yaml.safe_load(meta["node_parameters"]) if meta.get("node_parameters") else {}
    cfg = json.loads(meta["run_config"]) if meta.get("run_config") else {}
    screw = screw or node.get("screw") or cfg.get("craft", {}).get("screw") or "P6"
    if pitch_m is None:
        try:
            pitch_m = screw_preset(screw).pitch_m
        except (KeyError, ValueError):
            raise RecordingError(f"screw {screw!r}: not a preset (P4, P6, P8); give its pitch_m") from None
    g = gravity if gravity not in (None, "") else (node.get("gravity") or cfg.get("run", {}).get("gravity", "earth"))
    if isinstance(g, str):
        try:
            g = GRAVITY_PRESETS_M_S2[g] if g in GRAVITY_PRESETS_M_S2 else float(g)
        except ValueError:
            raise RecordingError(f"gravity {g!r}: a preset {sorted(GRAVITY_PRESETS_M_S2)} or m/s^2") from None
    if counts_per_rev is None:
        drive = cfg.get("craft", {}).get("drive", {})
        motor = drive.get("motor")
        counts_per_rev = drive.get("host_counts_per_rev") or \
            (GearmotorParams(**motor) if motor else GearmotorParams()).counts_per_output_rev
    return TrialConditions(screw, float(pitch_m), float(g), float(counts_per_rev),
                           math.nan if rpm_setpoint is None else float(rpm_setpoint))


def _trajectory(rec: Recording):
    """(source, times, tracked point, orientations (w, x, y, z), bridged frames)."""
    if rec.markers is not None and len(rec.markers) >= 2:
        track = rigid_track(rec.markers.t_s, rec.markers.values[:, :3])
        return "markers", track.t_s, track.pivot_m, track.orientation, int(track.bridged.sum())
    if rec.pose is not None and len(rec.pose) >= 2:
        return "pose", rec.pose.t_s, rec.pose.values[:, :3], rec.pose.values[:, 3:7], 0
    raise RecordingError(f"{rec.path}: no marker or rigid-body pose samples (topics in the file: "
                         f"{', '.join(sorted(rec.topics)) or 'none'}); check the topic mapping")


def _mean_in(series, lo: float, hi: float) -> np.ndarray:
    """Mean of a series' values over [lo, hi] (NaN if it is absent or has no sample there)."""
    if series is None:
        return np.array(math.nan)
    sel = (series.t_s >= lo) & (series.t_s <= hi)
    return series.values[sel].mean(axis=0) if sel.any() else np.full(series.values.shape[1:], math.nan)


def ripple_free_mean(series, lo: float, hi: float, period_s: float) -> np.ndarray:
    """Mean of a series over [lo, hi] without the ripple of period ``period_s``: the mean of
    its one-period moving average, centred, over [lo + T/2, hi - T/2] (a trapezoidal weight;
    it uses no sample outside [lo, hi]). A plain mean over a window that is not a whole
    number of periods carries part of a ripple (the screws' power pulses twice a turn), and a
    mean over whole periods jumps by a period as the window moves. Falls back to the plain
    mean when the window is shorter than two periods (or ``period_s`` is 0); the window is cut
    to the series' time span first (the mocap's stamps may run later than the power's)."""
    if series is None or not len(series):
        return np.array(math.nan)
    t, v = series.t_s, series.values.reshape(len(series.t_s), -1).astype(float)
    hi = min(hi, float(t[-1]))
    lo = max(lo, float(t[0]))
    if not (period_s > 0.0 and hi - lo >= 2.0 * period_s):
        return _mean_in(series, lo, hi)
    cum = np.concatenate([np.zeros((1, v.shape[1])), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], axis=0)])
    a, b = lo + 0.5 * period_s, hi - 0.5 * period_s
    grid = np.linspace(a, b, max(50, int(20 * (b - a) / period_s)))

    def integral(x):
        return np.column_stack([np.interp(x, t, cum[:, k]) for k in range(cum.shape[1])])

    smoothed = (integral(grid + 0.5 * period_s) - integral(grid - 0.5 * period_s)) / period_s
    return np.trapezoid(smoothed, grid, axis=0).reshape(series.values.shape[1:]) / (b - a)


def _slope(t, y, lo, hi) -> float:
    sel = (t >= lo) & (t <= hi)
    return float(np.polyfit(t[sel], y[sel], 1)[0]) if sel.sum() >= 2 else math.nan


def analyze_trial(rec: Recording, cond: TrialConditions, params: SteadyParams = SteadyParams(),
                  window: tuple[float, float] | None = None) -> dict:
    """The trial's row of the campaign table (module doc); ``window``: (start, end) [s] of the
    steady window, fixed by the caller (``steady.steady_state``), else the criterion's."""
    source, t, p, attitude, bridged = _trajectory(rec)
    tilt = tilt_rad(attitude)
    d = p[-1, :2] - p[0, :2]
    if np.linalg.norm(d) < 1e-9:
        raise RecordingError(f"{rec.path}: the craft did not move; no direction of travel")
    u = d / np.linalg.norm(d)
    along = (p[:, :2] - p[0, :2]) @ u
    across = (p[:, :2] - p[0, :2]) @ np.array([-u[1], u[0]])
    rpm_nominal = cond.rpm_setpoint
    if not math.isfinite(rpm_nominal) and rec.rpm_command is not None:
        rpm_nominal = float(np.median(np.abs(rec.rpm_command.values).mean(axis=1)))
    enc = rec.encoders
    rpm_for_window = rpm_nominal
    if not math.isfinite(rpm_for_window) and enc is not None and len(enc) >= 2:
        rpm_for_window = float(np.abs(np.diff(enc.values[[0, -1]], axis=0)).mean() / cond.counts_per_rev
                               / (enc.t_s[-1] - enc.t_s[0]) * 60.0)
    if not math.isfinite(rpm_for_window):
        raise RecordingError(f"{rec.path}: no rpm set-point and no encoder ticks; give rpm_setpoint")
    st = steady_state(t, along, rpm_for_window, params, tilt=tilt, window=window)
    row = dict(file=str(rec.path), screw=cond.screw, pitch_m=cond.pitch_m, gravity_m_s2=cond.gravity_m_s2,
               rpm_setpoint=rpm_nominal, trajectory_source=source, frames=len(t), bridged_frames=bridged,
               duration_s=float(t[-1] - t[0]), steady_reached=st.reached, steady_start_s=st.start_s,
               steady_end_s=st.end_s, steady_window_s=st.window_s, steady_note=st.reason,
               velocity_m_s=st.velocity_m_s, velocity_sem_m_s=st.velocity_sem_m_s, max_tilt_rad=float(tilt.max()),
               truncated=rec.truncated, warnings=len(rec.warnings))
    lo, hi = (st.start_s, st.end_s) if st.reached else (math.nan, math.nan)
    sel = (t >= lo) & (t <= hi)
    row["lateral_drift_m"] = float(across[sel][-1] - across[sel][0]) if sel.any() else math.nan
    row["vertical_drift_m"] = float(p[sel, 2][-1] - p[sel, 2][0]) if sel.any() else math.nan
    row["sinkage_m"] = float(p[0, 2] - p[-1, 2])  # over the whole trial: the lab's "depth" (paper, 2.1)
    screw_rpm = [math.nan, math.nan]
    if enc is not None and len(enc) >= 2:
        screw_rpm = [_slope(enc.t_s, enc.values[:, k].astype(float), lo, hi) / cond.counts_per_rev * 60.0
                     for k in range(2)]
    row["screw_rpm_left"], row["screw_rpm_right"] = screw_rpm
    from_encoders = all(math.isfinite(r) for r in screw_rpm)
    rpm = float(np.mean(screw_rpm)) if from_encoders else rpm_nominal
    row["screw_rpm"] = rpm
    row["rpm_source"] = "encoders" if from_encoders else "set-point"
    row["no_slip_velocity_m_s"] = cond.pitch_m * rpm / 60.0
    row["travel_ratio"] = st.velocity_m_s / row["no_slip_velocity_m_s"] if st.reached else math.nan
    row["slip"] = 1.0 - row["travel_ratio"]
    pulse_s = 30.0 / abs(rpm) if math.isfinite(rpm) and rpm else 0.0
    row["power_w"] = float(np.sum(ripple_free_mean(rec.screw_power, lo, hi, pulse_s)))  # both screws
    row["truth_velocity_m_s"] = row["truth_com_velocity_m_s"] = math.nan
    gt = rec.ground_truth
    if gt is not None and st.reached and len(gt) >= 2:
        com, tracked = _true_tracks(gt, t, p)
        for key, track in (("truth_com_velocity_m_s", com), ("truth_velocity_m_s", tracked)):
            a, b = np.interp([lo, hi], gt.t_s, (track[:, :2] - track[0, :2]) @ u)
            row[key] = float((b - a) / (hi - lo))
    rpm_true = float(np.mean(_mean_in(rec.screw_rpm_true, lo, hi))) if rec.screw_rpm_true is not None else rpm
    row["truth_travel_ratio"] = row["truth_velocity_m_s"] / (cond.pitch_m * rpm_true / 60.0)
    return row


def velocity_trace(rec: Recording, rpm: float, params: SteadyParams = SteadyParams(),
                   step_s: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The trial's local velocity through time, the lab's way: the tracked point's distance
    along the direction of travel (as ``analyze_trial``), its least-squares slope over sliding
    windows of the steady criterion's length (``steady.local_velocity``), sampled every
    ``step_s`` at the windows' centres. Returns (times [s], velocities [m/s])."""
    from .steady import local_velocity, window_length_s

    _, t, p, _, _ = _trajectory(rec)
    d = p[-1, :2] - p[0, :2]
    u = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    w = window_length_s(params, rpm)
    start, v = local_velocity(t, (p[:, :2] - p[0, :2]) @ u, w)
    if len(start) < 2:
        return np.zeros(0), np.zeros(0)
    centre = start + 0.5 * w
    grid = np.arange(math.ceil(centre[0] / step_s) * step_s, centre[-1] + 1e-9, step_s)
    return grid, np.interp(grid, centre, v)


def _true_tracks(gt, t, p) -> tuple[np.ndarray, np.ndarray]:
    """True centre-of-mass track and true track of the point the analysis followed: the
    body-frame offset of that point is the mean of R^T (p - x) over the trial."""
    from scipy.spatial.transform import Rotation, Slerp

    q = gt.values[:, 6:10]
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    inside = (t >= gt.t_s[0]) & (t <= gt.t_s[-1])
    at_t = Slerp(gt.t_s, rot)(t[inside])
    x_t = np.column_stack([np.interp(t[inside], gt.t_s, gt.values[:, k]) for k in range(3)])
    offset = at_t.inv().apply(p[inside] - x_t).mean(axis=0)
    return gt.values[:, :3], gt.values[:, :3] + rot.apply(offset)

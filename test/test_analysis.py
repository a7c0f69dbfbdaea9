"""The lab's analysis pipeline: on the node's recordings (against ground truth), on synthetic
campaigns with known answers, and on bad input."""
import math
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from screw_vehicle_sim.analysis.campaign import conditions, earth_fits, gravity_scaling, summarise, write_outputs
from screw_vehicle_sim.analysis.recording import (RecordingError, decode_point_stamped, decode_pose_stamped,
                                                  read_recording, topic_roles)
from screw_vehicle_sim.analysis.steady import SteadyParams
from screw_vehicle_sim.analysis.trajectory import rigid_track
from screw_vehicle_sim.analysis.trial import analyze_trial, conditions_from_recording

EARTH = 9.81


# ------------------------------------------------------------------ on the node's recordings

@pytest.fixture(scope="module")
def trial(node_recording):
    rec = read_recording(node_recording)
    return rec, analyze_trial(rec, conditions_from_recording(rec), SteadyParams())


def test_velocity_from_noisy_dropout_markers_matches_ground_truth_within_1_percent(trial):
    rec, row = trial
    seen = np.isfinite(rec.markers.values[:, :, 0])
    print(f"\n{row['frames']} frames, {row['bridged_frames']} bridged ({1 - seen.mean():.3f} of markers lost); "
          f"steady {row['steady_start_s']:.2f}-{row['steady_end_s']:.2f} s: {1e3 * row['velocity_m_s']:.3f} mm/s "
          f"vs ground truth {1e3 * row['truth_velocity_m_s']:.3f} mm/s; travel ratio {row['travel_ratio']:.4f} "
          f"vs {row['truth_travel_ratio']:.4f}; screws {row['screw_rpm']:.2f} rpm")
    assert row["bridged_frames"] > 0.05 * row["frames"]  # dropouts were there to bridge
    assert row["steady_reached"]
    assert row["velocity_m_s"] == pytest.approx(row["truth_velocity_m_s"], rel=0.01)
    # the slip ratio (actual / no-slip, the paper's) against the true one from the true screw speeds
    assert row["travel_ratio"] == pytest.approx(row["truth_travel_ratio"], rel=0.01)
    assert row["slip"] == pytest.approx(1.0 - row["truth_travel_ratio"], abs=0.01)
    assert row["rpm_source"] == "encoders" and row["screw_rpm"] == pytest.approx(60.0, rel=0.02)
    assert math.isfinite(row["power_w"]) and row["power_w"] > 0


def test_the_steady_window_excludes_the_start_up(trial):
    rec, row = trial
    gt = rec.ground_truth
    v = gt.values[:, 3]
    # the start-up: until the true forward speed first comes within 10 % of its steady value
    settled = gt.t_s[np.argmax(np.abs(v - row["truth_velocity_m_s"]) < 0.1 * row["truth_velocity_m_s"])]
    assert row["steady_start_s"] >= settled
    assert row["steady_end_s"] == pytest.approx(gt.t_s[-1], abs=0.05)


def test_over_the_criterions_own_window_held_fixed_a_trial_gives_the_same_figures(trial):
    rec, row = trial
    cond = conditions_from_recording(rec)
    held = analyze_trial(rec, cond, SteadyParams(), window=(row["steady_start_s"], row["steady_end_s"]))
    for key in ("velocity_m_s", "power_w", "screw_rpm", "travel_ratio", "lateral_drift_m", "steady_start_s"):
        assert held[key] == pytest.approx(row[key], rel=1e-9, abs=1e-12), key
    # a window starting later within the steady part: the same steady figures, within 1 %
    later = analyze_trial(rec, cond, SteadyParams(), window=(row["steady_start_s"] + 0.2, row["steady_end_s"]))
    assert later["steady_start_s"] == pytest.approx(row["steady_start_s"] + 0.2)
    assert later["velocity_m_s"] == pytest.approx(row["velocity_m_s"], rel=0.01)
    assert later["screw_rpm"] == pytest.approx(row["screw_rpm"], rel=0.01)


def test_the_sinkage_is_how_far_the_tracked_point_went_down_over_the_trial(trial):
    """The lab's "depth" (paper 2.1): from the markers, against the centre of mass's true drop
    between the same instants (the markers ride above it, so a pitch of a few degrees moves
    them by under a millimetre more)."""
    rec, row = trial
    gt = rec.ground_truth
    t0, t1 = rec.markers.t_s[0], rec.markers.t_s[-1]
    z = np.interp([t0, t1], gt.t_s, gt.values[:, 2])
    assert row["sinkage_m"] == pytest.approx(z[0] - z[1], abs=1e-3)
    assert row["sinkage_m"] > 0.002  # the craft does sink into the bed in this recording


def test_the_mocap_pose_is_the_true_pivot_within_the_noise_and_moves_forward(trial):
    """The node's camera: pose = the markers' centroid of the true pose, exposed latency_s
    before its stamp; marker noise 0.2 mm per axis."""
    from screw_vehicle_sim.craft.assembly import build_craft
    from screw_vehicle_sim.dem.integrate import quat_matrix
    from screw_vehicle_sim.dem.params import material_table
    from screw_vehicle_sim.sim.runs import load_run_config

    rec, _ = trial
    cfg = load_run_config("run_rft")
    pivot = build_craft(cfg.craft, material_table(cfg.materials)).markers_m.mean(axis=0)
    gt = rec.ground_truth
    true_pivot = np.array([v[:3] + quat_matrix(v[6:10]) @ pivot for v in gt.values])
    t = rec.pose.t_s - 5e-3
    ok = (t >= gt.t_s[0]) & (t <= gt.t_s[-1])
    expected = np.column_stack([np.interp(t[ok], gt.t_s, true_pivot[:, k]) for k in range(3)])
    err = rec.pose.values[ok, :3] - expected
    print(f"\nmocap pose error: rms {1e3 * np.sqrt((err ** 2).mean()):.3f} mm over {ok.sum()} poses")
    assert np.abs(err).max() < 1e-3
    x = rec.pose.values[:, 0]
    assert x[-1] - x[0] > 0.06  # 3 s at some 30 mm/s (P6 at 60 rpm on run_rft: 34 mm/s steady)
    m0 = rec.markers.values[:, 0, 0]
    m0 = m0[np.isfinite(m0)]
    assert m0[-1] - m0[0] == pytest.approx(x[-1] - x[0], abs=0.005)


# ------------------------------------------------------------------ trajectory and decoding

def test_rigid_track_recovers_a_moving_turning_body_through_dropouts():
    rng = np.random.default_rng(4)
    template = np.array([(0.040, 0.000, 0.068), (-0.035, 0.030, 0.068), (-0.025, -0.030, 0.068)])
    template = template - template.mean(axis=0)
    t = np.arange(0, 3, 1 / 120)
    yaw = 0.3 * t
    rot = Rotation.from_euler("z", yaw[:, None])
    pivot = np.column_stack([0.05 * t, 0.01 * np.sin(t), np.full_like(t, 0.1)])
    markers = np.stack([rot.apply(template[k]) + pivot for k in range(3)], axis=1)
    markers += rng.normal(0, 2e-4, markers.shape)
    lost = rng.random(markers.shape[:2]) < 0.15
    lost[200:210] = True  # a 10-frame blackout
    markers[lost] = np.nan
    track = rigid_track(t, markers)
    err = np.linalg.norm(track.pivot_m - pivot, axis=1)
    assert np.sqrt((err[~track.bridged] ** 2).mean()) < 2.5e-4  # full frames: about the noise / sqrt(3)
    assert err.max() < 2e-3  # bridged frames, blackout included
    yaw_est = Rotation.from_quat(track.orientation[:, [1, 2, 3, 0]]).as_euler("zyx")[:, 0]
    ref = yaw_est[~track.bridged][0] - yaw[~track.bridged][0]  # orientation relative to the template's frame
    assert np.abs(np.unwrap(yaw_est - yaw - ref)).max() < 0.02


@pytest.mark.parametrize("frame_id", ["", "w", "world", "mocap_frame_long"])
def test_fast_cdr_decoders_agree_with_rclpy(frame_id):
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import PointStamped, PoseStamped
    from rclpy.serialization import serialize_message

    p = PointStamped()
    p.header.stamp.sec, p.header.stamp.nanosec, p.header.frame_id = 12, 345_000_000, frame_id
    p.point.x, p.point.y, p.point.z = 1.5, -2.25, 3.125
    assert decode_point_stamped(serialize_message(p)) == (12.345, (1.5, -2.25, 3.125))
    q = PoseStamped()
    q.header.stamp.sec, q.header.frame_id = 7, frame_id
    q.pose.position.x, q.pose.orientation.w, q.pose.orientation.z = 0.5, 0.8, 0.6
    t, v = decode_pose_stamped(serialize_message(q))
    assert t == 7.0 and v == (0.5, 0.0, 0.0, 0.8, 0.0, 0.0, 0.6)


# ------------------------------------------------------------------ synthetic campaigns

def _row(screw, g, rpm, v, power=math.nan, pitch=0.06):
    return dict(screw=screw, gravity_m_s2=g, rpm_setpoint=rpm, screw_rpm=rpm, steady_reached=True, velocity_m_s=v,
                no_slip_velocity_m_s=pitch * rpm / 60.0, travel_ratio=v / (pitch * rpm / 60.0), power_w=power)


def test_fits_recover_known_slopes_r2_and_standard_errors():
    rpm = np.repeat([30.0, 60.0, 90.0, 120.0], 3)
    wiggle = np.tile([-1e-3, 0.0, 1e-3], 4) * np.array([1, 1, 1, -1, -1, -1, 1, 1, 1, -1, -1, -1])
    v = 0.656e-3 * rpm + 0.002 + wiggle
    rows = [_row("P6", EARTH, r, x) for r, x in zip(rpm, v)]
    f = earth_fits(rows)["P6"]["velocity_vs_rpm"]
    # the textbook least-squares estimates, computed independently
    X = np.column_stack([rpm, np.ones_like(rpm)])
    beta, res, *_ = np.linalg.lstsq(X, v, rcond=None)
    s2 = res[0] / (len(v) - 2)
    cov = s2 * np.linalg.inv(X.T @ X)
    r2 = 1 - res[0] / ((v - v.mean()) ** 2).sum()
    assert (f["slope"], f["intercept"]) == pytest.approx(tuple(beta), rel=1e-12)
    assert (f["slope_se"], f["intercept_se"]) == pytest.approx((math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])), rel=1e-9)
    assert f["r_squared"] == pytest.approx(r2, rel=1e-12)
    exact = earth_fits([_row("P8", EARTH, r, 0.855e-3 * r) for r in (30, 60, 90, 120)])["P8"]
    assert exact["velocity_vs_rpm"]["slope"] == pytest.approx(0.855e-3) and exact["velocity_vs_rpm"]["r_squared"] == 1.0
    assert exact["velocity_vs_no_slip"]["slope"] == pytest.approx(0.855e-3 * 60 / 0.06)
    c = {x["rpm_setpoint"]: x for x in conditions(rows)}[60.0]
    vs = v[rpm == 60.0]
    assert c["trials"] == 3 and c["velocity_m_s"] == pytest.approx(vs.mean())
    assert c["velocity_sem_m_s"] == pytest.approx(vs.std(ddof=1) / math.sqrt(3))


def test_an_exactly_scaled_campaign_is_100_percent_of_the_scaling_laws(tmp_path):
    k, c = 0.7e-3, 0.02  # V = k rpm, P = c rpm on Earth
    rows = [_row("P6", EARTH, r, k * r, c * r) for r in (30, 60, 90, 120)]
    for g, rpms in ((1.62, (12, 30, 45)), (0.27, (5, 12, 20))):
        q = g / EARTH
        for r in rpms:
            re = r / math.sqrt(q)  # the Earth-equivalent rpm
            rows.append(_row("P6", g, r, math.sqrt(q) * k * re, q**1.5 * c * re))
    scaling = gravity_scaling(conditions(rows), earth_fits(rows))
    assert len(scaling) == 6
    for s in scaling:
        assert s["velocity_percent"] == pytest.approx(100.0, rel=1e-9)
        if 30 <= s["earth_rpm"] <= 120:  # power is interpolated, not extrapolated
            assert s["power_percent"] == pytest.approx(100.0, rel=1e-9)
        else:
            assert math.isnan(s["power_percent"])
    from screw_vehicle_sim.analysis.pipeline import load_paper_reference

    write_outputs(rows, tmp_path, load_paper_reference())  # the figure with the paper's EDEM beside
    assert (tmp_path / "gravity_scaling.png").stat().st_size > 0


def test_a_level_effect_paired_over_beds_is_resolved_where_the_beds_scatter_far_more():
    """Beds scatter +-10 %; a setting that moves every bed's velocity by +0.5 % (runs 0.3 % apart
    otherwise) is *within* +-2 % paired over 12 beds, one that moves it by +6 % *differs*; the
    same +0.5 % on unshared beds is unresolved (Welch), with the beds that would tell."""
    from scipy import stats

    from screw_vehicle_sim.analysis.campaign import level_effects

    rng = np.random.default_rng(3)
    bed = 0.06 * np.exp(rng.normal(0.0, 0.10, 12))
    noise = lambda: rng.normal(0.0, 0.003, 12)  # noqa: E731
    ref = dict(enumerate(bed * (1 + noise())))
    small = dict(enumerate(bed * (1.005 + noise())))
    big = dict(enumerate(bed * (1.06 + noise())))
    big[5] = math.nan  # no steady state: left out, counted
    (r0, r1, r2) = level_effects({0.16: small, 0.20: big, 0.24: ref}, 0.24)
    assert r2["reference"] and "difference" not in r2
    assert r0["paired"] and r0["verdict"] == "within" and r0["difference"] == pytest.approx(0.005, abs=0.003)
    d = (np.array([small[s] for s in range(12)]) - np.array([ref[s] for s in range(12)])) / np.mean(list(ref.values()))
    assert r0["difference_sem"] == pytest.approx(d.std(ddof=1) / math.sqrt(12), rel=1e-12)
    half = stats.t.ppf(0.975, 11) * r0["difference_sem"]
    assert r0["interval"] == pytest.approx((d.mean() - half, d.mean() + half), rel=1e-12)
    assert r1["verdict"] == "differs" and r1["missing"] == 1 and r1["shared"] == 11
    assert r1["difference"] == pytest.approx(0.06, abs=0.01)
    apart = level_effects({1: {s + 100: v for s, v in small.items()}, 2: ref}, 2)[0]
    assert not apart["paired"] and apart["verdict"] == "unresolved"
    assert apart["beds_needed"] > 12 and abs(apart["interval"][1] - apart["interval"][0]) > 0.04


def test_the_median_paired_difference_stands_where_one_bed_carries_the_mean():
    """The width check's case: 21 beds whose runs differ by +0.5 % +- 2 %, and one bed whose
    run reared up and lost 40 %. The mean moves by 2 % and its interval widens; the median and
    its order-statistics interval ([x_(6), x_(16)] of 21, which covers 97.3 %) stay near +0.5 %.
    Drawn 2000 times without the outlier, the interval holds the true median at least 95 % of
    the time; with five beds there are too few for a 95 % interval."""
    from screw_vehicle_sim.analysis.campaign import level_effects, median_interval

    rng = np.random.default_rng(11)
    ref = dict(enumerate(0.058 * np.exp(rng.normal(0.0, 0.03, 22))))
    other = {s: v * (1.005 + rng.normal(0.0, 0.02)) for s, v in ref.items()}
    other[7] = 0.6 * ref[7]
    e = level_effects({0.26: other, 0.20: ref}, 0.20)[1]
    d = np.sort([(other[s] - ref[s]) / np.mean(list(ref.values())) for s in range(22)])
    assert e["median_difference"] == pytest.approx(np.median(d), rel=1e-12)
    assert e["difference"] < e["median_difference"] - 0.01  # the one bed drags the mean
    assert abs(e["median_difference"] - 0.005) < 0.01
    m, lo, hi = median_interval(d[1:])  # the 21 others
    assert (lo, hi) == (d[1:][5], d[1:][15])
    # the narrowest such interval: asked for 97 % it stays [x_(6), x_(16)] (it covers 97.3 %);
    # asked for 97.5 % it widens to [x_(5), x_(17)] (99.3 %)
    assert median_interval(d[1:], 0.97)[1:] == (d[1:][5], d[1:][15])
    assert median_interval(d[1:], 0.975)[1:] == (d[1:][4], d[1:][16])
    hits = 0
    for _ in range(2000):
        _, lo, hi = median_interval(rng.normal(0.005, 0.02, 21))
        hits += lo <= 0.005 <= hi
    assert hits / 2000 >= 0.95
    assert all(math.isnan(x) for x in median_interval([1.0, 2.0, 3.0, 4.0, 5.0])[1:])
    assert median_interval([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])[1:] == (1.0, 6.0)  # 6 values: 1 - 2/64 > 95 %


def test_a_count_effect_is_fishers_exact_test_of_the_two_levels():
    """Two runs of 22 tipped at one level, none of 56 at the reference: under the null the two
    tipped runs fall in the 22 with probability C(22, 2) / C(78, 2) = 0.077 (the more uneven
    split, both in the 56, is likelier than the one seen, so the two-sided p is that one
    term); an equal split gives p = 1."""
    from screw_vehicle_sim.analysis.campaign import count_effects

    wide = {s: s in (0, 7) for s in range(22)}
    lab = {s: False for s in range(56)}
    ref, other = count_effects({0.20: lab, 0.26: wide}, 0.20)
    assert ref["reference"] and (ref["events"], ref["runs"]) == (0, 56) and "p_value" not in ref
    assert (other["events"], other["runs"]) == (2, 22)
    assert other["p_value"] == pytest.approx(math.comb(22, 2) / math.comb(78, 2), rel=1e-9)
    same = count_effects({1: {0: True, 1: False}, 2: {0: True, 1: False}}, 1)[1]
    assert same["p_value"] == pytest.approx(1.0)


def test_a_level_effect_hidden_by_an_end_state_is_resolved_at_equal_state():
    """The coupling check's case: each run ends in an attitude (pitch, drawn anew for every run:
    sd 6 deg) that moves its velocity by -0.7 % a degree, far more than the level does. Paired
    over 12 beds the plain difference is unresolved; regressed on the pitch difference, a
    level that adds +0.5 % at equal pitch is *within* 2 % (its effect recovered), one that adds
    +6 % *differs*, and a level that tilts every run 12 deg further down shows as a pitch shift
    whose part of the plain difference (+8.4 %) is reported, its effect at equal pitch staying 0."""
    from screw_vehicle_sim.analysis.campaign import covariate_adjusted_effects, level_effects

    rng = np.random.default_rng(5)
    n, slope = 12, -0.007
    bed = 0.058 * np.exp(rng.normal(0.0, 0.03, n))

    def level(effect, pitch_shift=0.0):
        pitch = rng.normal(-5.0 + pitch_shift, 6.0, n)
        v = bed * (1 + effect + slope * (pitch + 5.0) + rng.normal(0.0, 0.002, n))
        return dict(enumerate(v)), dict(enumerate(pitch))

    (v_ref, p_ref), (v_small, p_small), (v_big, p_big), (v_tilt, p_tilt) = (
        level(0.0), level(0.005), level(0.06), level(0.0, pitch_shift=-12.0))
    values = {10: v_ref, 5: v_small, 4: v_big, 3: v_tilt}
    pitch = {10: p_ref, 5: p_small, 4: p_big, 3: p_tilt}
    plain = {r["level"]: r for r in level_effects({10: v_ref, 5: v_small}, 10)}
    assert plain[5]["verdict"] == "unresolved"
    rows = {r["level"]: r for r in covariate_adjusted_effects(values, pitch, 10)}
    assert set(rows) == {3, 4, 5} and all(r["shared"] == n for r in rows.values())
    small, big, tilt = rows[5], rows[4], rows[3]
    assert small["adjusted_verdict"] == "within" and small["adjusted_difference"] == pytest.approx(0.005, abs=0.004)
    assert small["slope"] == pytest.approx(slope, rel=0.15)
    assert np.polyfit(small["covariate_differences"], small["differences"], 1) == pytest.approx(
        [small["slope"], small["adjusted_difference"]], rel=1e-9)  # the pairs it hands back are the fit's
    assert small["adjusted_difference"] + small["via_covariate"] == pytest.approx(plain[5]["difference"], rel=1e-9)
    assert big["adjusted_verdict"] == "differs" and big["adjusted_difference"] == pytest.approx(0.06, abs=0.005)
    lo, hi = tilt["covariate_shift_interval"]
    assert hi < 0 and lo < -12.0 < hi  # the pitch shift is found and its interval holds the truth
    assert tilt["via_covariate"] == pytest.approx(0.084, abs=0.04) and abs(tilt["adjusted_difference"]) < 0.01
    v_ref[0] = math.nan  # no steady state on one bed: left out of the pairs
    assert covariate_adjusted_effects({10: v_ref, 5: v_small}, pitch, 10)[0]["shared"] == n - 1


def test_outputs_are_written(tmp_path):
    rows = [_row(s, EARTH, r, p * r / 60 * 0.7) for s, p in (("P4", 0.04), ("P8", 0.08)) for r in (45, 90)]
    summary = write_outputs(rows, tmp_path)
    for name in ("trials.csv", "conditions.csv", "summary.json", "summary.md", "velocity_vs_rpm.png",
                 "actual_vs_no_slip.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert summarise(rows)["trials"] == summary["trials"] == 4


# ------------------------------------------------------------------ bad input

def test_an_unknown_mapping_names_the_known_ones():
    with pytest.raises(RecordingError, match="hardware_vrpn_mocap"):
        topic_roles("optitrack_v9")


def test_a_mapping_pointing_at_the_wrong_type_is_refused(node_recording):
    with pytest.raises(RecordingError, match=r"/sim/ground_truth/odom holds nav_msgs/msg/Odometry.*PoseStamped"):
        read_recording(node_recording, {"mocap_pose": "/sim/ground_truth/odom"})


def test_a_recording_without_marker_or_pose_topics_says_what_it_has(node_recording):
    rec = read_recording(node_recording, {"encoders": "/screw_vehicle/encoders", "markers": ["/no/such/marker"]})
    with pytest.raises(RecordingError, match=r"no marker or rigid-body pose.*/screw_vehicle/encoders"):
        analyze_trial(rec, conditions_from_recording(rec))


def test_a_short_recording_reports_no_steady_window(node_recording, tmp_path):
    rec = read_recording(node_recording)
    keep = rec.markers.t_s < 0.4
    rec.markers.t_s, rec.markers.values = rec.markers.t_s[keep], rec.markers.values[keep]
    row = analyze_trial(rec, conditions_from_recording(rec), SteadyParams())
    assert not row["steady_reached"] and "window" in row["steady_note"] and math.isnan(row["velocity_m_s"])


def _markers_of(t, x, pitch):
    """Marker frames of a craft at forward position x(t), pitched nose-up by pitch(t) about its
    rear end (0.06 m behind the markers' centroid, as a craft rearing over its dug-in rear)."""
    template = np.array([(0.040, 0.000, 0.068), (-0.035, 0.030, 0.068), (-0.025, -0.030, 0.068)])
    rear = np.array([-0.06, 0.0, 0.0])
    rot = Rotation.from_euler("y", -pitch[:, None])  # nose-up is a negative rotation about y (REP-103: y left)
    return np.stack([rot.apply(template[k] - rear) + rear + np.column_stack([x, 0 * x, 0 * x])
                     for k in range(3)], axis=1)


def test_a_trial_in_which_the_craft_tips_over_is_flagged_not_measured():
    from screw_vehicle_sim.analysis.recording import Recording, Series
    from screw_vehicle_sim.analysis.trial import TrialConditions

    t = np.arange(0.0, 3.0, 1 / 120)
    x = 0.05 * t
    cond = TrialConditions("P6", 0.06, EARTH, 3200.0, 60.0)
    rows = {}
    for label, pitch in (("tilted", np.full_like(t, 0.3)), ("tipping", np.where(t < 2.0, 0.3, 0.3 + 1.5 * (t - 2.0)))):
        rec = Recording(path=f"<{label}>", markers=Series(t, _markers_of(t, x, pitch)), pose=None, encoders=None,
                        rpm_command=None, ground_truth=None, screw_power=None)
        rows[label] = analyze_trial(rec, cond, SteadyParams())
    # a craft that drives tilted at a constant 0.3 rad is measured (its markers keep their pace)
    assert rows["tilted"]["steady_reached"] and rows["tilted"]["velocity_m_s"] == pytest.approx(0.05, rel=1e-3)
    # (the tilt is from the first frame's attitude, the template's: a constant tilt reads as 0)
    assert rows["tilted"]["max_tilt_rad"] == pytest.approx(0.0, abs=1e-9)
    tip = rows["tipping"]
    assert not tip["steady_reached"] and math.isnan(tip["velocity_m_s"]) and "tipped" in tip["steady_note"]
    assert tip["max_tilt_rad"] == pytest.approx(1.5 * (t[-1] - 2.0), abs=1e-6)


def test_a_truncated_recording_warns_and_gives_the_readable_part(node_recording, tmp_path, caplog):
    data = node_recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(0.7 * len(data))])
    rec = read_recording(cut)
    assert rec.truncated and any("ends early" in w for w in rec.warnings)
    assert "ends early" in caplog.text
    full = read_recording(node_recording)
    assert 0.3 * len(full.markers) < len(rec.markers) < len(full.markers)
    row = analyze_trial(rec, conditions_from_recording(rec))
    assert row["truncated"] and row["frames"] == len(rec.markers)
    shutil.rmtree(tmp_path, ignore_errors=True)


def test_time_jumps_and_extra_topics_are_tolerated_and_reported(tmp_path):
    from rosbags.typesys import Stores, get_typestore

    from screw_vehicle_sim.recording.mcap_log import McapRecorder, offered_qos_yaml

    ts = get_typestore(Stores.ROS2_KILTED)
    T = ts.types
    rec = McapRecorder(tmp_path / "jumpy.mcap")
    qos = offered_qos_yaml("reliable", "volatile", 10)
    rec.add_channel("/vrpn_mocap/screw_craft/pose", "geometry_msgs/msg/PoseStamped", qos)
    rec.add_channel("/tf_unrelated", "std_msgs/msg/String", qos)
    stamps = list(np.arange(0.0, 1.0, 0.01)) + [0.5] + list(np.arange(2.0, 3.0, 0.01))  # a repeat, then a 1 s gap
    for k, t in enumerate(stamps):
        h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round(t % 1 * 1e9))),
                                     frame_id="world")
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.05 * t, y=0.0, z=0.1),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        msg = T["geometry_msgs/msg/PoseStamped"](header=h, pose=pose)
        rec.write("/vrpn_mocap/screw_craft/pose", ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"), k)
        rec.write("/tf_unrelated", ts.serialize_cdr(T["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"), k)
    rec.close()
    r = read_recording(tmp_path / "jumpy.mcap", "hardware_vrpn_mocap")
    assert len(r.pose) == len(stamps) - 1 and np.all(np.diff(r.pose.t_s) > 0)  # sorted, repeat dropped
    assert any("backwards" in w for w in r.warnings) and any("gaps longer" in w for w in r.warnings)
    assert "/tf_unrelated" in r.topics and r.markers is None
    np.testing.assert_allclose(r.pose.values[:, 0], 0.05 * r.pose.t_s, atol=1e-12)


def test_the_cli_analyses_a_rosbag2_folder_like_a_file(node_recording, tmp_path, capsys):
    from screw_vehicle_sim.cli import main

    bag = tmp_path / "bag"
    bag.mkdir()
    shutil.copy(node_recording, bag / "bag_0.mcap")
    assert main(["-q", "analyze", str(node_recording), str(bag), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "2 trials in 1 conditions" in out and "travel ratio" in out
    from screw_vehicle_sim.analysis.campaign import read_trials_csv

    rows = read_trials_csv(tmp_path / "out" / "trials.csv")
    assert rows[0]["velocity_m_s"] == rows[1]["velocity_m_s"]  # the same trial, read both ways
    assert (tmp_path / "out" / "velocity_vs_rpm.png").stat().st_size > 0


def test_a_mocap4r2_recording_is_read_through_its_mapping(tmp_path):
    """mocap4r2_optitrack_driver's /rigid_bodies (mocap4r2_msgs is not on PyPI: the types are
    registered from their .msg text, as a hardware recording carries them in its schemas)."""
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    from screw_vehicle_sim.craft.geometry import MarkerParams
    from screw_vehicle_sim.recording.mcap_log import LIBRARY, offered_qos_yaml

    marker = ("int8 USE_NAME=0\nint8 USE_INDEX=1\nint8 USE_BOTH=2\nint8 id_type\nint32 marker_index\n"
              "string marker_name\ngeometry_msgs/Point translation\n")
    body = "string rigid_body_name\nmocap4r2_msgs/Marker[] markers\ngeometry_msgs/Pose pose\n"
    bodies = "std_msgs/Header header\nuint32 frame_number\nmocap4r2_msgs/RigidBody[] rigidbodies\n"
    ts = get_typestore(Stores.ROS2_KILTED)
    types = {}
    for text, name in ((marker, "Marker"), (body, "RigidBody"), (bodies, "RigidBodies")):
        types.update(get_types_from_msg(text, f"mocap4r2_msgs/msg/{name}"))
    ts.register(types)
    T = ts.types
    from mcap.writer import Writer

    template = np.asarray(MarkerParams().positions_m)
    with open(tmp_path / "m4r2.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library=LIBRARY)
        text, _ = ts.generate_msgdef("mocap4r2_msgs/msg/RigidBodies", ros_version=2)
        sid = w.register_schema("mocap4r2_msgs/msg/RigidBodies", "ros2msg", text.encode())
        cid = w.register_channel("/rigid_bodies", "cdr", sid, {"offered_qos_profiles": offered_qos_yaml(
            "reliable", "volatile", 1000)})
        for k, t in enumerate(np.arange(0.0, 3.0, 1 / 120)):
            x = 0.04 * t
            P = T["geometry_msgs/msg/Point"]
            mk = [T["mocap4r2_msgs/msg/Marker"](id_type=1, marker_index=i, marker_name="",
                                                  translation=P(x=template[i, 0] + x, y=template[i, 1], z=template[i, 2]))
                  for i in range(3)]
            pose = T["geometry_msgs/msg/Pose"](position=P(x=x, y=0.0, z=0.1),
                                               orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
            other = T["mocap4r2_msgs/msg/RigidBody"](rigid_body_name="7", markers=[], pose=pose)
            craft = T["mocap4r2_msgs/msg/RigidBody"](rigid_body_name="1", markers=mk, pose=pose)
            ns = int(round(t * 1e9))
            h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                         frame_id="map")
            msg = T["mocap4r2_msgs/msg/RigidBodies"](header=h, frame_number=k, rigidbodies=[other, craft])
            w.add_message(cid, ns, ts.serialize_cdr(msg, "mocap4r2_msgs/msg/RigidBodies"), ns)
        w.finish()
    rec = read_recording(tmp_path / "m4r2.mcap", "hardware_mocap4r2")
    assert len(rec.markers) == len(rec.pose) == 360 and np.isfinite(rec.markers.values).all()
    row = analyze_trial(rec, conditions_from_recording(rec, screw="P4", rpm_setpoint=60.0))
    assert row["steady_reached"] and row["velocity_m_s"] == pytest.approx(0.04, rel=1e-6)
    assert row["rpm_source"] == "set-point" and row["travel_ratio"] == pytest.approx(1.0, rel=1e-6)

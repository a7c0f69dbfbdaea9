"""Drive chain: firmware PID -> Sabertooth -> DC gearmotor -> screw joint, against physics and protocols."""
import copy
import math
import random

import numpy as np
import pytest

from screw_vehicle_sim.config import validate
from screw_vehicle_sim.drive import (DriveParams, EncoderState, GearmotorParams, PacketError, bench_joint,
                                     command_rpm, motor_constants, motor_packet, motor_torque_nm, new_state,
                                     packet, parse_packet, power_to_voltage, pwm_to_power, reflected_inertia_kg_m2,
                                     run_on_joint, step)
from screw_vehicle_sim.drive.firmware import FirmwareParams, PidState, c_div, do_pid
from screw_vehicle_sim.drive.chain import direct_power
from screw_vehicle_sim.drive.sabertooth import clamp_power, duty, signed_power
from screw_vehicle_sim.errors import ConfigError

SCREW_INERTIA_KG_M2 = 2e-4  # ~0.5 kg of screw flights at ~20 mm radius (50 mm screw)
P = DriveParams()
C = motor_constants(P.motor)
RAD_S_PER_RPM = 2.0 * math.pi / 60.0


def _run_commanded(rpm, duration_s, load_torque_nm=0.0, command_period_s=0.1):
    """Closed loop on the bench joint, the host re-sending the set-point at 10 Hz."""
    state, joint = new_state(P), bench_joint(P, SCREW_INERTIA_KG_M2)
    samples = []
    for _ in range(round(duration_s / command_period_s)):
        command_rpm(P, state, rpm)
        samples += run_on_joint(P, state, joint, command_period_s, load_torque_nm=load_torque_nm)
    return samples


def _mean_rpm(samples, after_s):
    """Average speed over whole frames after ``after_s``: angle travelled / time."""
    t = np.array([s.time_s for s in samples])
    a = np.array([s.screw_angle_rad for s in samples])
    i = np.searchsorted(t, after_s)
    return (a[-1] - a[i]) / (t[-1] - t[i]) / RAD_S_PER_RPM


@pytest.mark.parametrize("rpm", [30.0, 60.0, 120.0, -60.0])
def test_no_load_reaches_setpoint_within_2_percent(rpm):
    samples = _run_commanded(rpm, 5.0)
    assert _mean_rpm(samples, 2.0) == pytest.approx(rpm, rel=0.02)


def test_constant_load_is_rejected_and_current_follows_torque():
    # The incremental PID integrates the speed error, so a steady load costs no steady speed error.
    load_nm = 1.0
    samples = _run_commanded(60.0, 6.0, load_torque_nm=load_nm)
    assert _mean_rpm(samples, 3.0) == pytest.approx(60.0, rel=0.02)
    late = [s for s in samples if s.time_s > 3.0]
    # Steady state: mean motor torque = load; the current is then on the datasheet line.
    m = P.motor
    expected_a = m.no_load_current_a + (m.stall_current_a - m.no_load_current_a) * load_nm / m.stall_torque_nm
    assert np.mean([s.joint_torque_nm for s in late]) == pytest.approx(load_nm, rel=0.02)
    assert np.mean([s.current_a for s in late]) == pytest.approx(expected_a, rel=0.02)


def test_stall_law_matches_datasheet():
    torque, current = motor_torque_nm(P.motor.rated_v, 0.0, C)
    assert torque == pytest.approx(P.motor.stall_torque_nm, rel=1e-9)
    assert current == pytest.approx(P.motor.stall_current_a, rel=1e-9)
    torque, current = motor_torque_nm(P.motor.rated_v, P.motor.no_load_rad_s, C)
    assert torque == pytest.approx(0.0, abs=1e-12)
    assert current == pytest.approx(P.motor.no_load_current_a, rel=1e-9)


def test_stall_through_chain_full_command():
    state = new_state(P)
    command_rpm(P, state, P.motor.no_load_rpm)  # far above what a held joint reaches: PID saturates
    last = run_on_joint(P, state, bench_joint(P, SCREW_INERTIA_KG_M2), 1.0, held=True)[-1]
    assert last.power == 126  # MAX_PWM -> 127 -> DE library clamp
    assert last.joint_torque_nm == pytest.approx(P.motor.stall_torque_nm, rel=0.01)
    assert last.current_a == pytest.approx(P.motor.stall_current_a, rel=0.01)
    assert last.mech_power_w == 0.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_torque_speed_line_half_speed_half_torque(sign):
    torque, _ = motor_torque_nm(sign * P.motor.rated_v, sign * 0.5 * P.motor.no_load_rad_s, C)
    assert torque == pytest.approx(sign * 0.5 * P.motor.stall_torque_nm, rel=0.01)


def test_gearmotor_never_creates_energy():
    # In all four quadrants V I - tau w = copper loss + friction loss + gearbox loss, the last >= 0:
    # the gearbox must not hand the joint more power than the motor shaft gives it, nor vice versa.
    w_nl = P.motor.no_load_rad_s
    for v in np.linspace(-12.0, 12.0, 25):
        for w in np.linspace(-2.0 * w_nl, 2.0 * w_nl, 41):
            torque, current = motor_torque_nm(v, w, C)
            copper_w = current ** 2 * C.resistance_ohm
            friction_w = C.k_t_nm_a * C.friction_current_a * abs(C.gear_ratio * w)
            assert v * current - torque * w >= copper_w + friction_w - 1e-9, (v, w)


def test_a_coasting_screw_stops_without_reversing_when_the_torque_is_held_over_each_step():
    """At power 0 (braked by its back-EMF and friction) a joint stepped the way the coupled craft
    steps it, the chain's torque held over each 2 ms interval and no stop at zero, comes to rest
    and never reverses: held kinetic friction would flip a slow joint's speed by dt T_f / J
    each step (0.02 rad/s here) and leave it hunting about zero."""
    state = new_state(P)
    inertia = SCREW_INERTIA_KG_M2 + reflected_inertia_kg_m2(P.motor)
    dt, speed, angle = 2e-3, 0.5, 0.0
    speeds = []
    for _ in range(500):
        s = step(P, state, dt, angle, speed)
        speed += s.joint_torque_nm / inertia * dt
        angle += speed * dt
        speeds.append(speed)
    assert min(speeds) >= 0.0
    assert speeds[-1] < 1e-4


@pytest.mark.parametrize("dt_s", [1e-3, 2e-3, 5e-3, 8e-3, 0.01])
def test_the_firmware_counts_its_frames_ticks_on_its_own_clock_whatever_the_step(dt_s):
    """The firmware's PID counts the encoder's ticks over its own 33 ms frames; a solver step
    that does not divide the frame must not change the windows: with the joint turning at a
    steady 60 rpm, every frame from the first sees speed x 33 ms of ticks (to the one tick of
    the count's own quantisation) at 1 to 10 ms steps. (Run at the next step's start instead, a
    frame counts up to one step more: 40 ms, +21 %, every few frames at 8 ms.) The torque acts
    from each frame's own time: over a 10 ms step the mean is that of the voltages before and
    after it, weighted by their time."""
    speed = 60.0 * RAD_S_PER_RPM
    expected = speed * P.firmware.pid_interval_ns * 1e-9 * P.motor.counts_per_output_rev / (2 * math.pi)
    state = new_state(P)
    command_rpm(P, state, 60.0)
    inputs, frames_seen, angle = [], 0, 0.0
    for k in range(round(1.0 / dt_s)):
        step(P, state, dt_s, angle, speed)
        angle += speed * dt_s
        if state.next_pid_ns != (frames_seen + 1) * P.firmware.pid_interval_ns:  # frames ran in this step
            frames_seen = state.next_pid_ns // P.firmware.pid_interval_ns - 1
            inputs.append(state.pid.prev_input)
    assert frames_seen >= 29
    assert max(abs(i - expected) for i in inputs[1:]) <= 1.0, (expected, inputs)


def test_a_frame_inside_a_step_sets_the_torque_from_its_own_time():
    """A step of 10 ms holding a PID frame 3 ms into it: the mean torque is 0.3 of the torque at
    the power before the frame plus 0.7 of that at the power after it (the joint held still)."""
    state = new_state(P)
    command_rpm(P, state, 60.0)
    state.time_ns = P.firmware.pid_interval_ns - 3_000_000  # the frame falls 3 ms into the step
    state.power = 5
    s = step(P, state, 0.01, 0.0, 0.0)
    assert state.power == 20  # the first frame's PWM, (20 x 106) / 50 = 42, is power 42 x 127 / 255 = 20
    torque = {p: motor_torque_nm(power_to_voltage(p, P.driver.supply_v), 0.0, C,
                                 duty(p) ** 2 * P.driver.source_resistance_ohm, P.driver.current_limit_a)[0]
              for p in (5, 20)}
    assert s.joint_torque_nm == pytest.approx(0.3 * torque[5] + 0.7 * torque[20], rel=1e-12)


def test_encoder_counts_exactly_with_non_integer_ratio():
    motor = GearmotorParams(gear_ratio=102.08, stall_torque_nm=34.0 * 9.80665e-2, no_load_rpm=100.0)
    cpr = motor.counts_per_output_rev
    assert cpr == pytest.approx(6533.12)
    enc, rng = EncoderState(cpr), random.Random(1)
    steps = [rng.uniform(-0.2e-3, 1.0e-3) for _ in range(200_000)]
    for k, d in enumerate(steps):
        enc.advance(d)
        if k % 20_000 == 0:  # at every check the count is the floor of the exact total, no drift
            assert enc.ticks == math.floor(math.fsum(steps[:k + 1]) * cpr / (2 * math.pi))
    # ...and after exactly N revolutions, N x CPR (6533.12 N, fraction kept, not lost).
    enc.advance(-math.fsum(steps))
    n_rev = 10
    for _ in range(100_000):
        enc.advance(n_rev * 2 * math.pi / 100_000)
    assert isinstance(enc.ticks, int)
    assert enc.ticks == round(n_rev * cpr) == 65331


def test_sabertooth_packets_and_quantization():
    assert packet(130, 0, 64) == bytes([130, 0, 64, 66])  # datasheet example
    assert parse_packet(motor_packet(128, 1, 127)) == (128, 0, 126)  # clamp +126
    assert parse_packet(motor_packet(128, 2, -127)) == (128, 5, 126)  # clamp -126, M2 backwards
    with pytest.raises(PacketError, match="checksum"):
        parse_packet(bytes([130, 0, 64, 67]))
    assert power_to_voltage(1, 12.0) == pytest.approx(12.0 / 127)
    samples = _run_commanded(60.0, 1.0)
    steps = np.array([s.voltage_v for s in samples]) / (12.0 / 127)
    assert np.allclose(steps, np.round(steps), atol=1e-9)  # every applied voltage is a 7-bit step


def test_firmware_integer_pid_frame():
    assert c_div(-2120, 50) == -42 and c_div(2120, 50) == 42  # C truncation, not floor
    s, gains = PidState(target_ticks_per_frame=106, moving=True), FirmwareParams().gains()
    do_pid(s.fields, gains)  # first frame, input 0: (20 * 106) / 50
    assert s.output == 42
    s.encoder = 30  # second frame: (20 * 76 - 12 * 30) / 50 = 23.2 -> 23
    do_pid(s.fields, gains)
    assert s.output == 65
    assert pwm_to_power(255, 255) == 127 and pwm_to_power(-3, 255) == -1


def test_watchdog_stops_motor_when_commands_stop():
    state, joint = new_state(P), bench_joint(P, SCREW_INERTIA_KG_M2)
    command_rpm(P, state, 60.0)  # once, never again
    before = run_on_joint(P, state, joint, 1.95)
    assert before[-1].screw_rpm == pytest.approx(60.0, rel=0.05)
    after = run_on_joint(P, state, joint, 3.0)
    stopped = [s for s in after if s.time_s > P.firmware.auto_stop_s + 0.001]
    assert all(s.power == 0 and s.target_ticks_per_frame == 0 for s in stopped)
    assert abs(after[-1].screw_rpm) < 0.1  # back-EMF braking and friction spin it down
    assert state.rpm_setpoint == 0.0


@pytest.mark.parametrize("rpm", [float("nan"), 250.0, -201.0, float("inf")])
def test_bad_rpm_command_names_field_and_range(rpm):
    with pytest.raises(ConfigError, match=r"rpm: must be a finite number in \[-200, 200\] rpm"):
        command_rpm(P, new_state(P), rpm)


def test_bad_params_name_field_and_range():
    with pytest.raises(ConfigError, match=r"drive.driver.supply_v: Input should be greater than or equal to 6 "):
        validate(DriveParams, {"driver": {"supply_v": -12.0}}, root="drive")
    with pytest.raises(ConfigError, match=r"motor.rated_v: Input should be greater than 0"):
        validate(DriveParams, {"motor": {"rated_v": -12.0}})
    with pytest.raises(ConfigError, match=r"stall_torque_nm: .* gearbox efficiency of 1\.[0-9]+, outside \(0, 1\]"):
        validate(GearmotorParams, {"stall_torque_nm": 4.0})
    for dt_s in (float("nan"), 0.0, 1e-12):  # under the firmware clock's nanosecond
        with pytest.raises(ConfigError, match=r"dt_s: must be a finite number >= 1e-9 s"):
            step(P, new_state(P), dt_s, 0.0, 0.0)
    state = new_state(P)
    command_rpm(P, state, 60.0)
    step(P, state, 1e-3, 0.01, 6.0)
    before = copy.deepcopy(state)
    for angle, speed in ((float("nan"), 6.0), (0.02, float("inf"))):  # a diverged joint
        with pytest.raises(ConfigError, match=r"joint_angle_rad, joint_speed_rad_s: must be finite"):
            step(P, state, 1e-3, angle, speed)
        assert state == before  # nothing already counted is lost


def test_a_current_limit_caps_the_stall_torque_on_the_datasheet_line():
    # torque is linear in current above the no-load current: capped at I_lim it is
    # stall torque x (I_lim - I_0) / (I_stall - I_0)
    m = P.motor
    torque, current = motor_torque_nm(m.rated_v, 0.0, C, current_limit_a=2.0)
    assert current == pytest.approx(2.0)
    assert torque == pytest.approx(m.stall_torque_nm * (2.0 - m.no_load_current_a)
                                   / (m.stall_current_a - m.no_load_current_a), rel=1e-9)


def test_a_sagging_supply_adds_its_resistance_at_full_duty():
    # the bus sags by R_s I_bus; at full duty I_bus is the motor current, so the stall current
    # is V / (R_winding + R_s)
    params = validate(DriveParams, {"driver": {"source_resistance_ohm": 2.0}})
    state = new_state(params)
    command_rpm(params, state, params.motor.no_load_rpm)
    last = run_on_joint(params, state, bench_joint(params, SCREW_INERTIA_KG_M2), 1.0, held=True)[-1]
    r_winding = P.motor.rated_v / P.motor.stall_current_a
    duty = abs(last.power) / 127
    assert last.current_a == pytest.approx(duty * P.motor.rated_v / (r_winding + duty ** 2 * 2.0), rel=1e-6)


def test_a_gear_ratio_off_the_catalogue_slows_the_screw_while_the_encoders_report_the_set_point():
    m = P.motor
    true = m.model_copy(update={"gear_ratio": 52.5, "no_load_rpm": m.no_load_rpm / 1.05,
                                "stall_torque_nm": m.stall_torque_nm * 1.05})
    params = P.model_copy(update={"motor": true, "host_counts_per_rev": m.counts_per_output_rev})
    state, joint = new_state(params), bench_joint(params, SCREW_INERTIA_KG_M2)
    samples = []
    for _ in range(50):
        command_rpm(params, state, 60.0)
        samples += run_on_joint(params, state, joint, 0.1)
    assert _mean_rpm(samples, 2.0) == pytest.approx(60.0 / 1.05, rel=0.02)
    late = [s for s in samples if s.time_s >= 2.0]
    rpm_from_ticks = ((late[-1].encoder_ticks - late[0].encoder_ticks) / params.host_cpr
                      / (late[-1].time_s - late[0].time_s) * 60.0)
    assert rpm_from_ticks == pytest.approx(60.0, rel=0.02)


def test_the_power_the_firmware_sets_is_the_packets_round_trip_over_the_whole_range():
    """The compiled frame sets the Sabertooth power as ``clamp_power`` of the PWM's power; that
    is what a ``Sabertooth::motor`` packet sends and the driver reads back, for every PWM."""
    for pwm in range(-P.firmware.max_pwm, P.firmware.max_pwm + 1):
        power = pwm_to_power(pwm, P.firmware.max_pwm)
        _, command, data = parse_packet(motor_packet(P.driver.address, P.driver.motor, power))
        assert signed_power(command, data)[1] == clamp_power(power)


def test_a_crafts_chains_stepped_in_one_call_are_each_chain_stepped_alone():
    """``CraftDrives`` steps its chains as rows of two arrays in one call: every sample and the
    state of each are those of the same chain stepped alone, through set-points, a direct
    Sabertooth packet and the watchdog."""
    from screw_vehicle_sim.craft.drives import CraftDrives

    params = validate(DriveParams, {"driver": {"source_resistance_ohm": 0.5}})
    dt_s, rng = 0.004, random.Random(7)
    drives = CraftDrives(params, interval_s=dt_s, record=True)
    alone = [new_state(params) for _ in range(2)]
    joints = [bench_joint(params, SCREW_INERTIA_KG_M2) for _ in range(2)]
    expected = [[], []]
    for i in range(1500):  # 6 s: the last 3 without a command
        if i < 750 and i % 25 == 0:
            rpm = [rng.uniform(-120, 120), rng.uniform(-120, 120)]
            drives.command(rpm)
            for st, r in zip(alone, rpm):
                command_rpm(params, st, r)
        if i == 400:
            direct_power(drives.states[1], -90)
            direct_power(alone[1], -90)
        phi = np.array([j.angle_rad for j in joints])
        phidot = np.array([j.speed_rad_s for j in joints])
        torques = drives(i * dt_s, phi, phidot)
        for k, (st, joint) in enumerate(zip(alone, joints)):
            s = step(params, st, dt_s, joint.angle_rad, joint.speed_rad_s)
            expected[k].append(s)
            assert torques[k] == s.joint_torque_nm
            joint.speed_rad_s += (s.joint_torque_nm - 0.2 * joint.speed_rad_s) / joint.inertia_kg_m2 * dt_s
            joint.angle_rad += joint.speed_rad_s * dt_s
    assert drives.samples == expected
    assert list(drives.states) == alone
    assert list(drives.latest) == [e[-1] for e in expected]
    assert all(s.power == 0 and s.rpm_setpoint == 0.0 for s in alone)  # the watchdog stopped both


def test_a_crafts_chains_refuse_a_joint_that_is_not_finite_and_keep_what_they_counted():
    """A diverged joint (NaN or inf angle or speed) is a clear error, before any chain moves: the
    compiled encoder would otherwise count it as some integer."""
    from screw_vehicle_sim.craft.drives import CraftDrives

    drives = CraftDrives(P, interval_s=0.004)
    drives.command([60.0, 60.0])
    drives(0.0, np.array([0.01, 0.02]), np.array([6.0, 6.0]))
    ints, floats, last = drives.ints.copy(), drives.floats.copy(), drives.last.copy()
    for phi, phidot in (([0.03, np.nan], [6.0, 6.0]), ([0.03, 0.04], [np.inf, 6.0])):
        with pytest.raises(ConfigError, match=r"joint_angle_rad, joint_speed_rad_s: must be finite"):
            drives(0.004, np.array(phi), np.array(phidot))
        np.testing.assert_array_equal(drives.ints, ints)
        np.testing.assert_array_equal(drives.floats, floats)
        np.testing.assert_array_equal(drives.last, last)
    with pytest.raises(ConfigError, match=r"phi, phidot: 2 joints expected"):
        drives(0.004, np.array([0.03]), np.array([6.0]))
    with pytest.raises(ValueError, match="angle_change_rad: must be finite"):
        EncoderState(P.motor.counts_per_output_rev).advance(float("nan"))


def test_parameters_compare_after_the_kernels_used_them():
    """The kernels' constants are not cached on the parameters (arrays in a pydantic model's
    ``__dict__`` make ``==`` between two models raise): a configuration still compares."""
    from screw_vehicle_sim.craft.drives import CraftDrives

    a, b = DriveParams(), DriveParams()
    CraftDrives(a, interval_s=0.004), CraftDrives(b, interval_s=0.004)
    step(a, new_state(a), 0.004, 0.0, 0.0), step(b, new_state(b), 0.004, 0.0, 0.0)
    assert a == b and a != validate(DriveParams, {"driver": {"supply_v": 11.0}})


def test_a_chains_integer_entries_take_integers_only():
    state = new_state(P)
    state.power = 50
    with pytest.raises(TypeError):
        state.power = 50.7  # would be truncated to 50 without a word
    assert state.power == 50

# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The simulated KRC's per-cycle logic (KrcCore.step/receive) without sockets or clocks."""

import math

from lwr4_fri_bridge import kinematics
from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.handshake import (ECHO_INDEX, FallbackReason, KrlPhase, PHASE_INDEX,
                                           REASON_INDEX, REQUEST_INDEX, SESSIONS_INDEX)
from lwr4_fri_bridge.fri.protocol import CommandPacket, MeasurementPacket, mirror_joint_position
from lwr4_fri_bridge.kinematics import chain
from lwr4_fri_bridge.kinematics.frames import relative_frame
from lwr4_fri_bridge.robot_types import FriControl, FriQuality, FriState, LWR4_LIMITS
from lwr4_fri_bridge.sim.arm_model import wire_jacobian
from lwr4_fri_bridge.sim.config import SimulatorConfig
from lwr4_fri_bridge.sim.faults import FaultConfig
from lwr4_fri_bridge.sim.krc import (check_command, CommandStatus, KrcCore, POSITION_TOLERANCE_RAD,
                                     SPEED_TOLERANCE_RAD)
import numpy as np
import pytest

REMOTE = ('127.0.0.1', 40000)
CYCLE_MS = 2
PERIOD_NS = CYCLE_MS * 1_000_000
LATENCY_NS = 150_000


class FakeRemote:
    """Plays the remote against a KrcCore on a fake clock: one answer per measurement."""

    def __init__(self, **config) -> None:
        """Create and open the core at time zero."""
        config.setdefault('quality_hold_s', 0.02)
        self.core = KrcCore(SimulatorConfig(remote=REMOTE, cycle_ms=CYCLE_MS, **config),
                            record=True)
        self.t_ns = 0
        self.seq = 0
        self.request = 0
        self.ints = [0] * 16
        self.core.start(0)
        self.msr = self.core.step(0)

    def cycle(self, jnt_pos=None, *, answer: bool = True, latency_ns: int = LATENCY_NS,
              **cmd_fields) -> MeasurementPacket:
        """Answer the current measurement (mirror by default) and step to the next."""
        if answer:
            self.send(jnt_pos, latency_ns=latency_ns, **cmd_fields)
        self.t_ns += PERIOD_NS
        self.msr = self.core.step(self.t_ns)
        return self.msr

    def send(self, jnt_pos=None, *, latency_ns: int = LATENCY_NS, refl=None,
             source=REMOTE, **cmd_fields) -> CommandStatus:
        """Send one command answering the current measurement."""
        self.seq += 1
        self.ints[REQUEST_INDEX - 1] = self.request
        q = mirror_joint_position(self.msr) if jnt_pos is None else tuple(jnt_pos)
        cmd = CommandPacket(send_seq_count=self.seq & 0xFFFF,
                            refl_seq_count=self.msr.send_seq_count if refl is None else refl,
                            krl_int=tuple(self.ints), jnt_pos=q, **cmd_fields)
        return self.core.receive(self.t_ns + latency_ns, protocol.encode_command(cmd), source)

    def until(self, condition, max_cycles: int = 500, **kwargs) -> MeasurementPacket:
        """Mirror until ``condition(msr)`` holds."""
        for _ in range(max_cycles):
            if condition(self.msr):
                return self.msr
            self.cycle(**kwargs)
        raise AssertionError(f'condition not met; last phase {phase(self.msr)}')

    def enter_command(self) -> MeasurementPacket:
        """Ask for command mode and mirror until the KRC is in it."""
        self.request = 1
        return self.until(lambda m: m.state == FriState.CMD)


def phase(msr: MeasurementPacket) -> KrlPhase:
    """Return the KRL phase the measurement reports."""
    return KrlPhase(msr.krl_int[PHASE_INDEX - 1])


def reason(msr: MeasurementPacket) -> FallbackReason:
    """Return the fallback reason the measurement reports."""
    return FallbackReason(msr.krl_int[REASON_INDEX - 1])


def test_first_measurement_is_monitor_mode_with_the_fixed_fields():
    """friOpen: MON, position control, drives on, sample times = cycle, safety 1.0."""
    msr = FakeRemote().msr
    assert (msr.state, phase(msr), msr.quality) == (
        FriState.MON, KrlPhase.OPENED_MONITOR, FriQuality.UNACCEPTABLE)
    assert msr.control == FriControl.POSITION
    assert msr.power == protocol.POWER_ALL_ON
    assert msr.desired_msr_sample_time == msr.desired_cmd_sample_time == CYCLE_MS * 1e-3
    assert msr.safety_limits == 1.0
    assert msr.send_seq_count == 1
    q0 = tuple(math.radians(v) for v in (0, 30, 0, -60, 0, 60, 0))
    assert msr.msr_jnt_pos == pytest.approx(q0)
    assert msr.cmd_jnt_pos == pytest.approx(q0)
    assert msr.cmd_jnt_pos_fri_offset == (0.0,) * 7
    assert len(protocol.encode_measurement(msr)) == protocol.MSR_SIZE


def test_cartesian_data_comes_from_the_kinematics_module():
    """The msrCartPos is FK as [R|p] row-major; Jacobian rows are X, Y, Z, RZ, RY, RX."""
    msr = FakeRemote().msr
    q = msr.msr_jnt_pos
    pose = kinematics.forward_kinematics(q)
    np.testing.assert_allclose(np.reshape(msr.msr_cart_pos, (3, 4)), pose[:3, :], atol=1e-12)
    assert msr.msr_cart_pos[3::4] == pytest.approx(tuple(pose[:3, 3]))
    jac = kinematics.jacobian(q)
    np.testing.assert_allclose(np.reshape(msr.jacobian, (6, 7)), jac[[0, 1, 2, 5, 4, 3], :],
                               atol=1e-12)
    np.testing.assert_allclose(np.reshape(msr.cmd_cart_pos, (3, 4)), pose[:3, :], atol=1e-12)
    assert msr.cmd_cart_pos_fri_offset == (1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0)


def test_plausible_torques_and_temperatures():
    """Gravity torques are non-zero on A2 and A3, symmetric mass matrix, ~30 degC drives."""
    msr = FakeRemote().msr
    assert abs(msr.gravity[1]) > 5.0 and abs(msr.gravity[3]) > 1.0
    assert msr.gravity[0] == pytest.approx(0.0, abs=1e-9)
    assert msr.msr_jnt_trq == pytest.approx(msr.gravity)
    mass = np.reshape(msr.mass_matrix, (7, 7))
    np.testing.assert_allclose(mass, mass.T, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(mass) > 0.0)
    assert all(29.0 < t < 40.0 for t in msr.temperature)
    assert msr.est_ext_jnt_trq == (0.0,) * 7


def test_quality_rises_and_the_handshake_enters_command_mode():
    """Request 1, quality held, friStart: CMD with the mirror rule intact."""
    remote = FakeRemote()
    hold = remote.msr.cmd_jnt_pos
    msr = remote.until(lambda m: m.quality == FriQuality.PERFECT)
    assert phase(msr) == KrlPhase.OPENED_MONITOR
    msr = remote.enter_command()
    assert phase(msr) == KrlPhase.COMMAND
    assert msr.krl_int[SESSIONS_INDEX - 1] == 1
    assert mirror_joint_position(msr) == pytest.approx(hold)
    assert msr.answer_rate == 1.0
    assert msr.latency == pytest.approx(LATENCY_NS * 1e-9)
    assert msr.jitter == pytest.approx(0.0, abs=1e-12)


def test_commands_move_the_arm_and_are_mirrored_back():
    """In CMD jntPos is the command: cmdJntPos + offset reports it; the arm follows."""
    remote = FakeRemote()
    msr = remote.enter_command()
    start = mirror_joint_position(msr)
    step = 0.5 * LWR4_LIMITS.velocity[0] * CYCLE_MS * 1e-3
    target = list(start)
    for _ in range(40):
        target[0] += step
        msr = remote.cycle(target)
        assert msr.cmd_jnt_pos == pytest.approx(start)
        assert mirror_joint_position(msr) == pytest.approx(target, abs=1e-6)  # float32
    for _ in range(20):
        msr = remote.cycle(target)
    assert msr.msr_jnt_pos[0] == pytest.approx(target[0], abs=1e-5)
    assert msr.state == FriState.CMD
    moved = kinematics.forward_kinematics(msr.msr_jnt_pos)
    np.testing.assert_allclose(np.reshape(msr.msr_cart_pos, (3, 4)), moved[:3, :], atol=1e-12)
    offset = np.vstack((np.reshape(msr.cmd_cart_pos_fri_offset, (3, 4)), [0, 0, 0, 1]))
    base = np.vstack((np.reshape(msr.cmd_cart_pos, (3, 4)), [0, 0, 0, 1]))
    np.testing.assert_allclose(base @ offset, kinematics.forward_kinematics(target), atol=1e-6)


def test_servo_lags_a_few_milliseconds():
    """After a step the measured joint covers about 63 % of it within 4 ms."""
    remote = FakeRemote()
    msr = remote.enter_command()
    target = list(mirror_joint_position(msr))
    target[3] += 0.9 * LWR4_LIMITS.velocity[3] * CYCLE_MS * 1e-3
    before = msr.msr_jnt_pos[3]
    remote.cycle(target)
    msr = remote.cycle(target)  # the command is active from here
    msr = remote.cycle(target)
    fraction = (msr.msr_jnt_pos[3] - before) / (target[3] - before)
    assert 0.5 < fraction < 0.8


def test_monitor_mode_ignores_commands():
    """A non-mirrored command in MON changes nothing."""
    remote = FakeRemote()
    hold = remote.msr.cmd_jnt_pos
    jump = [v + 0.3 for v in hold]
    for _ in range(20):
        msr = remote.cycle(jump)
    assert msr.state == FriState.MON
    assert msr.cmd_jnt_pos == pytest.approx(hold)
    assert msr.msr_jnt_pos == pytest.approx(hold)


@pytest.mark.parametrize('joint, delta, expected', [
    (0, 0.1, FallbackReason.SPEED_LIMIT),
    (6, -0.05, FallbackReason.SPEED_LIMIT),
    (3, float('nan'), FallbackReason.POSITION_LIMIT),
])
def test_limit_violation_falls_back_and_holds(joint, delta, expected):
    """A command that breaks a limit is not executed; the KRC holds the last command."""
    remote = FakeRemote()
    msr = remote.enter_command()
    target = list(mirror_joint_position(msr))
    target[0] += 0.001
    msr = remote.cycle(target)
    msr = remote.cycle(target)
    good = mirror_joint_position(msr)
    bad = list(target)
    bad[joint] += delta
    msr = remote.cycle(bad)
    msr = remote.cycle(bad)
    assert (msr.state, phase(msr), reason(msr)) == (FriState.MON, KrlPhase.FAULT, expected)
    assert msr.cmd_jnt_pos == pytest.approx(good)
    assert msr.cmd_jnt_pos_fri_offset == (0.0,) * 7
    violations = remote.core.summary()['limit_violations']
    assert [(v['reason'], v['joint']) for v in violations] == [(expected.name, joint + 1)]


def test_position_limit_is_checked_with_a_float32_tolerance():
    """Exactly at the limit (as float32) passes; a step beyond it fails."""
    upper = LWR4_LIMITS.upper[0]
    at_limit = float(np.float32(upper))
    previous = [upper - 1e-4] + [0.0] * 6
    assert check_command([at_limit] + [0.0] * 6, previous, 0.001) is None
    beyond = upper + 2 * POSITION_TOLERANCE_RAD
    result = check_command([beyond] + [0.0] * 6, previous, 0.001)
    assert result.reason == FallbackReason.POSITION_LIMIT and result.joint == 0
    assert result.limit_rad == upper


def test_speed_limit_is_velocity_times_cycle():
    """A step of v_max * T passes, slightly more fails."""
    vmax = LWR4_LIMITS.velocity[4]
    ok = [0.0] * 7
    ok[4] = vmax * 0.004
    assert check_command(ok, [0.0] * 7, 0.004) is None
    too_far = list(ok)
    too_far[4] += 2 * SPEED_TOLERANCE_RAD
    result = check_command(too_far, [0.0] * 7, 0.004)
    assert result.reason == FallbackReason.SPEED_LIMIT and result.joint == 4


def test_position_limit_fallback_near_the_end_stop():
    """A slow command past the A1 end stop gives POSITION_LIMIT."""
    remote = FakeRemote(initial_joints_deg=(169.9, 30, 0, -60, 0, 60, 0))
    msr = remote.enter_command()
    target = list(mirror_joint_position(msr))
    for _ in range(20):
        target[0] += 0.0002
        msr = remote.cycle(target)
        if msr.state != FriState.CMD:
            break
    assert reason(msr) == FallbackReason.POSITION_LIMIT
    assert msr.cmd_jnt_pos[0] <= LWR4_LIMITS.upper[0]


def _moving_a2(remote: FakeRemote, step: float) -> tuple[list[float], float]:
    """Enter command mode and move A2 by ``step`` per cycle for 5 cycles; (target, A2 now)."""
    msr = remote.enter_command()
    target = list(mirror_joint_position(msr))
    for _ in range(5):
        target[1] += step
        msr = remote.cycle(target)
    return target, mirror_joint_position(msr)[1]


def test_one_missed_answer_is_bridged_two_fall_back():
    """One miss extrapolates the last command; a second in a row gives MISSED_ANSWERS."""
    remote = FakeRemote()
    step = 0.0005
    target, active = _moving_a2(remote, step)
    msr = remote.cycle(answer=False)  # the bridged cycle: extrapolated by one step
    assert msr.state == FriState.CMD
    assert mirror_joint_position(msr)[1] == pytest.approx(active + step, abs=1e-6)
    target[1] += 2 * step
    msr = remote.cycle(target)
    assert msr.state == FriState.CMD
    remote.cycle(answer=False)
    msr = remote.cycle(answer=False)
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.MISSED_ANSWERS)
    assert remote.core.summary()['bridged'] >= 1


def test_max_missed_in_row_bridges_that_many_then_falls_back():
    """With --max-missed-in-row 3, three misses in a row are bridged, a fourth falls back."""
    remote = FakeRemote(max_missed_in_row=3)
    step = 0.0005
    _, active = _moving_a2(remote, step)
    for k in range(1, 4):
        msr = remote.cycle(answer=False)
        assert msr.state == FriState.CMD
        assert mirror_joint_position(msr)[1] == pytest.approx(active + k * step, abs=1e-6)
    msr = remote.cycle(answer=False)
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.MISSED_ANSWERS)


def test_max_missed_in_row_is_checked():
    """Out of 1..50 or not an integer: refused with the option's name."""
    for bad in (0, 51, 2.0, True):
        with pytest.raises(ValueError, match='--max-missed-in-row'):
            SimulatorConfig(remote=REMOTE, max_missed_in_row=bad)


def test_late_answers_count_as_missed():
    """An answer arriving after the next measurement is late, not answered."""
    remote = FakeRemote()
    remote.cycle()
    msr = remote.msr
    remote.t_ns += PERIOD_NS
    remote.msr = remote.core.step(remote.t_ns)
    status = remote.core.receive(remote.t_ns + 1000, protocol.encode_command(CommandPacket(
        send_seq_count=99, refl_seq_count=msr.send_seq_count)), REMOTE)
    assert status == CommandStatus.LATE
    summary = remote.core.summary()
    assert summary['late'] == 1 and summary['missed'] == 1


def test_foreign_garbage_duplicates_and_unknown_refl_are_counted():
    """Nothing malformed or foreign disturbs the exchange; all of it is counted."""
    remote = FakeRemote()
    core = remote.core
    good = protocol.encode_command(CommandPacket(send_seq_count=5,
                                                 refl_seq_count=remote.msr.send_seq_count))
    assert core.receive(1, good, ('127.0.0.1', 40001)) == CommandStatus.FOREIGN
    assert core.receive(2, good, ('127.0.0.2', REMOTE[1])) == CommandStatus.FOREIGN
    assert core.receive(3, b'\x00' * 10, REMOTE) == CommandStatus.INVALID
    assert core.receive(4, good[:6] + b'\x06\x20' + good[8:], REMOTE) == CommandStatus.INVALID
    assert core.receive(5, good, REMOTE) == CommandStatus.IN_TIME
    assert core.receive(6, good, REMOTE) == CommandStatus.DUPLICATE
    older = protocol.encode_command(CommandPacket(send_seq_count=4))
    assert core.receive(7, older, REMOTE) == CommandStatus.STALE
    weird = protocol.encode_command(CommandPacket(send_seq_count=6, refl_seq_count=4000))
    assert core.receive(8, weird, REMOTE) == CommandStatus.UNKNOWN_REFL
    summary = core.summary()
    assert summary['foreign_datagrams'] == 2
    assert summary['commands_rejected']['wrong size'] == 1
    assert summary['commands_rejected']['wrong datagram id'] == 1
    assert summary['commands_rejected']['duplicate'] == 1
    assert summary['commands_rejected']['stale'] == 1
    assert summary['commands_rejected']['unknown_refl'] == 1
    msr = remote.cycle(answer=False)
    assert msr.answer_rate == 1.0


def test_drives_off_powers_down_ignores_commands_then_falls_back():
    """Drives off: power 0, CMD for the KRL reaction time, commands ignored, DRIVES_OFF."""
    remote = FakeRemote(faults=FaultConfig(drives_off_at_s=0.3, drives_on_at_s=0.5))
    msr = remote.enter_command()
    assert msr.timestamp < 0.3
    target = list(mirror_joint_position(msr))
    while msr.power != 0:
        msr = remote.cycle(target)
    held = mirror_joint_position(msr)
    measured = msr.msr_jnt_pos
    seen_cmd_without_power = 0
    wild = [v + 0.2 for v in target]
    while msr.state == FriState.CMD:
        assert protocol.must_mirror(msr)
        seen_cmd_without_power += 1
        msr = remote.cycle(wild)  # ignored: the drives are off
    assert seen_cmd_without_power >= 1
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.DRIVES_OFF)
    assert mirror_joint_position(msr) == pytest.approx(held, abs=1e-12)
    assert msr.msr_jnt_pos == measured
    assert remote.core.summary()['limit_violations'] == []
    msr = remote.until(lambda m: m.power == protocol.POWER_ALL_ON)
    remote.request = 0
    msr = remote.until(lambda m: phase(m) == KrlPhase.OPENED_MONITOR)
    msr = remote.enter_command()
    assert msr.krl_int[SESSIONS_INDEX - 1] == 2


def test_monitor_at_forces_one_fallback():
    """--monitor-at fires in command mode with FORCED_MONITOR, once."""
    remote = FakeRemote(faults=FaultConfig(monitor_at_s=0.2))
    remote.enter_command()
    msr = remote.until(lambda m: m.state == FriState.MON)
    assert msr.timestamp >= 0.2
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.FORCED_MONITOR)
    remote.request = 0
    remote.until(lambda m: phase(m) == KrlPhase.OPENED_MONITOR)
    msr = remote.enter_command()
    for _ in range(100):
        msr = remote.cycle()
    assert msr.state == FriState.CMD
    assert remote.core.summary()['monitor_at_fired']


def test_user_data_echo_channel():
    """Index 16 of int, real and bool is echoed; other indices carry the handshake."""
    remote = FakeRemote()
    remote.ints[ECHO_INDEX - 1] = -12345
    reals = [0.0] * 16
    reals[ECHO_INDEX - 1] = 2.5
    msr = remote.cycle(krl_real=tuple(reals), krl_bool=(1 << 15) | 0x3)
    assert msr.krl_int[ECHO_INDEX - 1] == -12345
    assert msr.krl_real[ECHO_INDEX - 1] == 2.5
    assert msr.krl_bool_at(16) and not msr.krl_bool_at(1)
    ints, real, bools = remote.core.frm_data
    assert ints[ECHO_INDEX - 1] == -12345 and bools == (1 << 15) | 0x3


def test_close_sends_closing_and_the_record_has_every_row():
    """close() reports CLOSING; the record holds every command and cycle."""
    remote = FakeRemote()
    remote.enter_command()
    for _ in range(10):
        remote.cycle()
    msr = remote.core.close(remote.t_ns + PERIOD_NS)
    assert (msr.state, phase(msr), reason(msr)) == (
        FriState.MON, KrlPhase.CLOSING, FallbackReason.PROGRAM_END)
    rec = remote.core.recording()
    n_cmd, n_cyc = remote.seq, remote.core.summary()['cycles_sent']
    assert rec['cmd_jnt_pos'].shape == (n_cmd, 7) and rec['cmd_jnt_pos'].dtype == np.float32
    assert rec['msr_jnt_pos'].shape == (n_cyc, 7)
    assert list(rec['cmd_send_seq']) == list(range(1, n_cmd + 1))
    assert set(rec['cmd_status']) == {CommandStatus.IN_TIME}
    assert FriState.CMD in set(rec['cmd_state'])
    assert float(rec['cycle_s']) == CYCLE_MS * 1e-3


def _scripted_run(ahead: bool) -> tuple[list[bytes], dict]:
    """Run moves, misses, a speed violation and drives off; with or without prepare()."""
    remote = FakeRemote(faults=FaultConfig(drives_off_at_s=1.2, drives_on_at_s=1.3))
    writer = protocol.MeasurementWriter()
    sent = []

    def cycle(target=None, answer=True):
        if answer and remote.send(target) is CommandStatus.IN_TIME and ahead:
            remote.core.prepare(writer)
        remote.t_ns += PERIOD_NS
        remote.msr = remote.core.step(remote.t_ns)
        msr = remote.msr
        sent.append(bytes(writer.write(msr)))
        assert sent[-1] == protocol.encode_measurement(msr)
        # Exactly the kinematics of the joints it reports, each cycle.
        assert msr.msr_cart_pos == chain.flange_rows(msr.msr_jnt_pos)
        assert msr.jacobian == wire_jacobian(chain.link_frames(msr.msr_jnt_pos))
        q_cmd = mirror_joint_position(msr)
        assert msr.cmd_cart_pos_fri_offset == pytest.approx(relative_frame(
            msr.cmd_cart_pos, chain.flange_rows(q_cmd)), abs=1e-12)

    remote.enter_command()
    for k in range(700):
        if remote.msr.state != FriState.CMD:
            remote.request = 0 if phase(remote.msr) == KrlPhase.FAULT else 1
            cycle()
            continue
        target = list(mirror_joint_position(remote.msr))
        for j in range(7):
            target[j] += 0.3 * LWR4_LIMITS.velocity[j] * CYCLE_MS * 1e-3 * math.cos(0.01 * k + j)
        if k == 150:
            target[2] += 2.0 * LWR4_LIMITS.velocity[2] * CYCLE_MS * 1e-3  # too fast
        cycle(target, answer=k % 97 != 0)
    return sent, remote.core.summary()


def test_computing_ahead_changes_no_byte():
    """prepare() after each in-time answer: the same measurements, the same summary."""
    plain, plain_summary = _scripted_run(ahead=False)
    ahead, ahead_summary = _scripted_run(ahead=True)
    assert ahead_summary == plain_summary
    assert plain_summary['limit_violations'] and plain_summary['drive_events']
    assert plain_summary['bridged'] >= 3 and plain_summary['sessions'] >= 3
    assert ahead == plain

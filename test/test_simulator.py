# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The KRC simulator as a separate process, driven by a FriEndpoint over loopback UDP."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

from lwr4_fri_bridge import SIM_MODULE
from lwr4_fri_bridge.fri import protocol
from lwr4_fri_bridge.fri.endpoint import FriEndpoint
from lwr4_fri_bridge.fri.handshake import (FallbackReason, KrlPhase, PHASE_INDEX, REASON_INDEX,
                                           REQUEST_INDEX, SESSIONS_INDEX)
from lwr4_fri_bridge.fri.protocol import MeasurementPacket, mirror_joint_position, must_mirror
from lwr4_fri_bridge.robot_types import FriQuality, FriState, LWR4_LIMITS
from lwr4_fri_bridge.sim.simulator import RobotSimulator, SimulatorConfig
import numpy as np
import pytest
from sim_helpers import FUNCTIONAL_MISSED_IN_ROW

SIM = [sys.executable, '-m', SIM_MODULE]
START_TIMEOUT_S = 20.0  # interpreter and numpy start-up on a loaded machine
RECV_TIMEOUT_S = 1.0
PHASE_TIMEOUT_S = 5.0


def phase(msr: MeasurementPacket) -> KrlPhase:
    """Return the KRL phase a measurement reports."""
    return KrlPhase(msr.krl_int[PHASE_INDEX - 1])


def reason(msr: MeasurementPacket) -> FallbackReason:
    """Return the fallback reason a measurement reports."""
    return FallbackReason(msr.krl_int[REASON_INDEX - 1])


def describe(msr: MeasurementPacket | None) -> str:
    """Summarise a measurement for failure messages."""
    if msr is None:
        return 'no measurement'
    return (f't={msr.timestamp:.3f}s state={FriState(msr.state).name} phase={phase(msr).name} '
            f'reason={reason(msr).name} quality={FriQuality(msr.quality).name} '
            f'power=0x{msr.power:02x}')


class SimProcess:
    """A running ``lwr4_fri_sim`` and the path of its summary."""

    def __init__(self, proc: subprocess.Popen, summary_path) -> None:
        """Wrap the process."""
        self.proc = proc
        self.summary_path = summary_path

    def finish(self, sig: int = signal.SIGTERM) -> dict:
        """Signal the process, check it exits with 0 and return its summary."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        _, err = self.proc.communicate(timeout=20)
        assert self.proc.returncode == 0, err
        with open(self.summary_path, encoding='utf-8') as f:
            return json.load(f)


class Remote:
    """The test's remote: a FriEndpoint that answers every measurement."""

    def __init__(self, endpoint: FriEndpoint) -> None:
        """Wrap the endpoint."""
        self.ep = endpoint
        self.msr: MeasurementPacket | None = None
        self.sent: list[tuple[float, ...]] = []

    def request(self, value: int) -> None:
        """Set ``$FRI_FRM_INT[1]`` for every following command."""
        self.ep.set_krl_int(REQUEST_INDEX, value)

    def exchange(self, command=None, timeout_s: float = RECV_TIMEOUT_S) -> MeasurementPacket:
        """
        Receive one measurement and answer it.

        :param command: ``command(msr)`` returns the joints to send, or None to mirror;
            the mirror is sent whenever the KRC ignores commands anyway
        """
        msr = self.ep.recv(timeout_s)
        assert msr is not None, f'the simulator stopped sending; last: {describe(self.msr)}'
        self.msr = msr
        q = None if command is None or must_mirror(msr) else command(msr)
        if q is None:
            q = self.ep.answer_mirror()
        else:
            self.ep.answer(q)
        self.sent.append(tuple(q))
        return msr

    def until(self, done, timeout_s: float = PHASE_TIMEOUT_S, command=None,
              first_timeout_s: float = RECV_TIMEOUT_S) -> MeasurementPacket:
        """Exchange until ``done(msr)``; fail with the last measurement after the timeout."""
        deadline = time.monotonic() + timeout_s
        recv_timeout = first_timeout_s
        while time.monotonic() < deadline:
            msr = self.exchange(command, recv_timeout)
            recv_timeout = RECV_TIMEOUT_S
            if done(msr):
                return msr
        pytest.fail(f'timed out after {timeout_s} s; last: {describe(self.msr)}')

    def start(self) -> MeasurementPacket:
        """Wait for the simulator's first measurement."""
        return self.until(lambda m: True, START_TIMEOUT_S, first_timeout_s=START_TIMEOUT_S)

    def enter_command(self) -> MeasurementPacket:
        """Ask for command mode and mirror until the KRC is in it."""
        self.request(1)
        msr = self.until(lambda m: m.state == FriState.CMD)
        assert phase(msr) == KrlPhase.COMMAND
        return msr

    def drain(self) -> list[MeasurementPacket]:
        """Mirror until the simulator has closed; return every measurement seen."""
        seen = []
        while True:
            msr = self.ep.recv(RECV_TIMEOUT_S)
            if msr is None:
                return seen
            seen.append(msr)
            self.msr = msr
            if phase(msr) == KrlPhase.CLOSING:
                return seen
            self.ep.answer_mirror()


@pytest.fixture
def endpoint():
    """Bind the remote's endpoint on an ephemeral loopback port, accepting only 127.0.0.1."""
    ep = FriEndpoint('127.0.0.1', 0, krc_address='127.0.0.1')
    yield ep
    ep.close()


@pytest.fixture
def launch(endpoint, tmp_path):
    """Start ``lwr4_fri_sim`` aimed at the endpoint; kill it at the end of the test."""
    procs = []

    def _launch(*args: str) -> SimProcess:
        summary = tmp_path / f'summary{len(procs)}.json'
        # The remote here is this test process: bridge its stalls (see sim_helpers).
        cmd = SIM + ['--remote', f'127.0.0.1:{endpoint.address[1]}', '--summary',
                     str(summary), '--max-missed-in-row', str(FUNCTIONAL_MISSED_IN_ROW), *args]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                text=True)
        procs.append(proc)
        return SimProcess(proc, summary)

    yield _launch
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)


def _ramp(start, joint: int, step: float):
    """Return a command function that moves one joint by ``step`` per cycle."""
    state = {'q': list(start)}

    def command(msr: MeasurementPacket) -> tuple[float, ...]:
        state['q'][joint] += step
        return tuple(state['q'])

    return command, state


def test_remote_drives_monitor_command_monitor(endpoint, launch):
    """Monitor -> command (a smooth A1 move) -> monitor, all over loopback UDP at 2 ms."""
    sim = launch('--cycle-ms', '2', '--quality-hold-s', '0.1')
    remote = Remote(endpoint)
    msr = remote.start()
    assert (msr.state, phase(msr)) == (FriState.MON, KrlPhase.OPENED_MONITOR)
    assert msr.desired_cmd_sample_time == pytest.approx(0.002)
    remote.until(lambda m: m.quality >= FriQuality.OK)
    msr = remote.enter_command()
    assert msr.krl_int[SESSIONS_INDEX - 1] == 1
    start = mirror_joint_position(msr)
    amplitude, steps = math.radians(2.0), 150
    for k in range(1, steps + 40):
        target = list(start)
        target[0] += amplitude * 0.5 * (1.0 - math.cos(math.pi * min(k, steps) / steps))
        msr = remote.exchange(lambda m, q=tuple(target): q)
        assert msr.state == FriState.CMD, describe(msr)
    assert msr.msr_jnt_pos[0] == pytest.approx(start[0] + amplitude, abs=1e-4)
    assert mirror_joint_position(msr)[0] == pytest.approx(start[0] + amplitude, abs=1e-6)
    remote.request(0)
    msr = remote.until(lambda m: m.state == FriState.MON)
    assert (phase(msr), reason(msr)) == (KrlPhase.OPENED_MONITOR, FallbackReason.STOP_REQUESTED)
    assert mirror_joint_position(msr)[0] == pytest.approx(start[0] + amplitude, abs=1e-6)
    summary = sim.finish()
    assert [t['phase'] for t in summary['transitions']] == [
        'OPENED_MONITOR', 'STARTING', 'COMMAND', 'OPENED_MONITOR', 'CLOSING']
    assert summary['limit_violations'] == []
    assert summary['sessions'] == 1
    assert summary['answered'] > 200


def test_one_ms_cycle_keeps_its_deadlines_and_reaches_good_quality(endpoint, launch):
    """
    At 1 ms a Python remote that answers everything reaches OK or PERFECT; no drift.

    How often, how fast and at what cost are timing figures, which ``benchmarks/bench_node.py``
    prints (a shared test machine stalls processes at random).
    """
    sim = launch('--cycle-ms', '1', '--duration-s', '1.5')
    remote = Remote(endpoint)
    remote.start()
    seen = remote.drain()
    summary = sim.finish()
    late = [m.quality for m in seen if m.timestamp > 0.5]
    assert len(late) > 100
    assert max(late) >= FriQuality.OK
    loop = summary['loop']
    # Sent cycles plus skipped deadlines fill the 1.5 s grid (1500 deadlines and the CLOSING
    # measurement; a skip at the very end may count a deadline or two past it): no drift.
    assert 1495 <= summary['cycles_sent'] + loop['overruns'] <= 1503
    assert summary['latency_us']['count'] == summary['answered'] > 100
    assert loop['cycle_cost_us']['count'] == summary['cycles_sent'] - 1


def test_quality_degrades_under_answer_loss_and_recovers(endpoint, launch):
    """Losing 20 % of the answers for 0.8 s degrades to BAD or worse, then recovers."""
    sim = launch('--cycle-ms', '2', '--drop-cmd', '0.2', '--faults-from', '0.6',
                 '--faults-until', '1.4', '--seed', '3')
    remote = Remote(endpoint)
    msr = remote.start()
    history = []
    while msr.timestamp < 2.4:
        msr = remote.exchange()
        history.append((msr.timestamp, msr.quality))
    summary = sim.finish()
    before = [q for t, q in history if t < 0.6]
    during = [q for t, q in history if 0.9 < t < 1.4]
    after = [q for t, q in history if t > 1.9]
    assert max(before) >= FriQuality.OK
    assert during and max(during) <= FriQuality.BAD, during
    assert sum(q >= FriQuality.OK for q in after) / len(after) >= 0.8
    assert summary['faults']['commands_dropped'] > 50
    assert summary['missed'] >= summary['faults']['commands_dropped']


def test_limit_violations_fall_back_and_a_new_session_starts(endpoint, launch):
    """Past the A1 end stop: POSITION_LIMIT; a too-fast A4 step: SPEED_LIMIT; both hold."""
    sim = launch('--cycle-ms', '10', '--quality-hold-s', '0.1',
                 '--initial-joints-deg', '169.5', '30', '0', '-60', '0', '60', '0')
    remote = Remote(endpoint)
    remote.start()
    msr = remote.enter_command()
    command, state = _ramp(mirror_joint_position(msr), 0, math.radians(0.4))
    msr = remote.until(lambda m: m.state != FriState.CMD, command=command)
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.POSITION_LIMIT)
    held = mirror_joint_position(msr)
    assert held[0] <= LWR4_LIMITS.upper[0] + 1e-6
    assert state['q'][0] > LWR4_LIMITS.upper[0]
    msr = remote.until(lambda m: True)
    assert mirror_joint_position(msr) == held and msr.msr_jnt_pos[0] <= LWR4_LIMITS.upper[0]

    remote.request(0)
    remote.until(lambda m: phase(m) == KrlPhase.OPENED_MONITOR)
    msr = remote.enter_command()
    assert msr.krl_int[SESSIONS_INDEX - 1] == 2
    before = mirror_joint_position(msr)
    jump = list(before)
    jump[3] += 2.0 * LWR4_LIMITS.velocity[3] * 0.010
    msr = remote.until(lambda m: m.state != FriState.CMD, command=lambda m: tuple(jump))
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.SPEED_LIMIT)
    assert mirror_joint_position(msr) == pytest.approx(before, abs=1e-6)
    summary = sim.finish()
    assert [(v['reason'], v['joint']) for v in summary['limit_violations']] == [
        ('POSITION_LIMIT', 1), ('SPEED_LIMIT', 4)]
    assert summary['sessions'] == 2


def test_garbage_and_foreign_datagrams_do_not_disturb_the_exchange(endpoint, launch):
    """Garbage and foreign packets to either side are counted and dropped; CMD goes on."""
    sim = launch('--cycle-ms', '5', '--quality-hold-s', '0.05')
    remote = Remote(endpoint)
    remote.start()
    msr = remote.enter_command()
    krc = endpoint.peer
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(('127.0.0.1', 0))
    other_host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other_host.bind(('127.0.0.2', 0))
    wild = tuple(v + 0.5 for v in mirror_joint_position(msr))
    sent_to_krc = garbage_from_remote = 0
    try:
        for k in range(150):
            msr = remote.exchange()
            assert msr.state == FriState.CMD, describe(msr)
            if k % 10 == 5:
                # To the KRC: garbage and a valid but wild command from a foreign port, and
                # garbage from the remote's own socket (its address is the configured one).
                stranger.sendto(b'\x00' * 17, krc)
                stranger.sendto(protocol.encode_command(protocol.CommandPacket(
                    send_seq_count=1000 + k, refl_seq_count=msr.send_seq_count,
                    krl_int=(1,) + (0,) * 15, jnt_pos=wild)), krc)
                endpoint._sock.sendto(b'\xff' * 376, krc)
                sent_to_krc += 2
                garbage_from_remote += 1
                # To the remote: junk from a foreign port, a measurement from another host.
                stranger.sendto(b'junk', endpoint.address)
                other_host.sendto(protocol.encode_measurement(protocol.MeasurementPacket(
                    send_seq_count=msr.send_seq_count + 1, state=2)), endpoint.address)
    finally:
        stranger.close()
        other_host.close()
    remote.request(0)
    remote.until(lambda m: m.state == FriState.MON)
    summary = sim.finish()
    stats = endpoint.stats
    # Junk from a foreign port and measurements from another host: both come from a source
    # other than the live KRC, so both are foreign (dropped before decoding).
    assert stats.foreign == 30
    assert stats.rejected_total == 0
    assert summary['foreign_datagrams'] == sent_to_krc
    assert summary['commands_rejected']['wrong datagram id'] == garbage_from_remote
    assert summary['limit_violations'] == []
    assert [t['phase'] for t in summary['transitions']] == [
        'OPENED_MONITOR', 'STARTING', 'COMMAND', 'OPENED_MONITOR', 'CLOSING']


def test_duplicates_reordering_and_loss_show_in_the_remote_counters(endpoint, launch):
    """Injected duplicates, reordering and loss appear as the endpoint's counters."""
    sim = launch('--cycle-ms', '2', '--duplicate', '0.05', '--reorder', '0.05',
                 '--drop-msr', '0.05', '--seed', '9', '--duration-s', '1.2')
    remote = Remote(endpoint)
    remote.start()
    remote.drain()
    summary = sim.finish()
    faults, stats = summary['faults'], endpoint.stats
    assert faults['measurements_duplicated'] > 5 and faults['measurements_reordered'] > 5
    assert 0 < stats.duplicates <= faults['measurements_duplicated']
    assert 0 < stats.stale <= faults['measurements_reordered']
    assert stats.lost >= faults['measurements_dropped'] - 1 > 0
    assert summary['missed'] >= faults['measurements_dropped']


def test_drives_off_powers_down_and_the_remote_must_mirror(endpoint, launch):
    """Drives off: power 0 while still CMD, the mirror value holds, then DRIVES_OFF."""
    sim = launch('--cycle-ms', '4', '--quality-hold-s', '0.05', '--drives-off-at', '1.0',
                 '--drives-on-at', '1.4')
    remote = Remote(endpoint)
    remote.start()
    msr = remote.enter_command()
    assert msr.timestamp < 1.0, 'command mode was reached too late for this test'
    command, _ = _ramp(mirror_joint_position(msr), 0, 1e-4)
    msr = remote.until(lambda m: m.power == 0, command=command)
    held, measured = mirror_joint_position(msr), msr.msr_jnt_pos
    powered_off = [msr]
    while msr.state == FriState.CMD:
        msr = remote.exchange(command)
        powered_off.append(msr)
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.DRIVES_OFF)
    assert any(m.state == FriState.CMD for m in powered_off)
    for m in powered_off + [msr]:
        assert must_mirror(m)
        assert mirror_joint_position(m) == pytest.approx(held, abs=1e-6)
        assert m.msr_jnt_pos == measured
    msr = remote.until(lambda m: m.power == protocol.POWER_ALL_ON)
    assert msr.timestamp >= 1.4
    remote.request(0)
    remote.until(lambda m: phase(m) == KrlPhase.OPENED_MONITOR)
    msr = remote.enter_command()
    assert msr.krl_int[SESSIONS_INDEX - 1] == 2
    summary = sim.finish()
    assert [e['power'] for e in summary['drive_events']] == [0, protocol.POWER_ALL_ON]
    assert summary['limit_violations'] == []


def test_monitor_at_forces_a_fallback_with_its_reason(endpoint, launch):
    """--monitor-at: FAULT with FORCED_MONITOR at that time; the robot holds."""
    sim = launch('--cycle-ms', '4', '--quality-hold-s', '0.05', '--monitor-at', '0.8')
    remote = Remote(endpoint)
    remote.start()
    msr = remote.enter_command()
    assert msr.timestamp < 0.8, 'command mode was reached too late for this test'
    command, state = _ramp(mirror_joint_position(msr), 2, 2e-4)
    msr = remote.until(lambda m: m.state == FriState.MON, command=command)
    assert (phase(msr), reason(msr)) == (KrlPhase.FAULT, FallbackReason.FORCED_MONITOR)
    assert msr.timestamp >= 0.8
    held = mirror_joint_position(msr)
    assert held[2] == pytest.approx(state['q'][2], abs=3e-4 + 1e-6)
    summary = sim.finish()
    assert summary['monitor_at_fired']
    assert summary['transitions'][-2]['reason'] == 'FORCED_MONITOR'


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_signals_end_cleanly_with_summary_and_record(endpoint, launch, tmp_path, sig):
    """SIGTERM/SIGINT: CLOSING is sent, exit 0, the summary and the record are written."""
    record = tmp_path / 'record.npz'
    sim = launch('--cycle-ms', '2', '--quality-hold-s', '0.05', '--record', str(record))
    remote = Remote(endpoint)
    remote.start()
    msr = remote.enter_command()
    command, _ = _ramp(mirror_joint_position(msr), 5, 1e-4)
    for _ in range(50):
        remote.exchange(command)
    sim.proc.send_signal(sig)
    remote.until(lambda m: phase(m) == KrlPhase.CLOSING, command=command)
    summary = sim.finish(sig)
    assert summary['transitions'][-1]['phase'] == 'CLOSING'
    assert summary['transitions'][-1]['reason'] == 'PROGRAM_END'
    with np.load(record) as rec:
        n = len(rec['cmd_send_seq'])
        assert rec['cmd_jnt_pos'].dtype == np.float32 and rec['cmd_jnt_pos'].shape == (n, 7)
        assert n >= 50 and list(rec['cmd_send_seq']) == list(range(1, n + 1))
        np.testing.assert_array_equal(rec['cmd_jnt_pos'], np.float32(remote.sent[:n]))
        assert FriState.CMD in set(rec['cmd_state'])
        assert rec['msr_jnt_pos'].shape == (len(rec['cycle_seq']), 7)
        assert float(rec['cycle_s']) == 0.002


#: Repetitions of each two-signal stop. Before the handler only set a flag, 1 in 10 to 1 in
#: 20 of these stops hung (measured); a third variant, a burst, hung 3 in 10.
SIGNAL_RUNS = 20
#: Simulators started and stopped at once (their start-up is the slow part of the test).
SIGNAL_BATCH = 10


def _busy_wait_ns(ns: int) -> None:
    until = time.perf_counter_ns() + ns
    while time.perf_counter_ns() < until:
        pass


def _signal_pair(first: int, second: int):
    """Return a sender of two signals whose gap sweeps 0..95 us over the runs."""
    def send(proc: subprocess.Popen, run: int) -> None:
        proc.send_signal(first)
        _busy_wait_ns((run % 20) * 5_000)  # the race: the second one inside the first's handler
        proc.send_signal(second)
    return send


def _signal_burst(proc: subprocess.Popen, run: int) -> None:
    """Alternate SIGTERM and SIGINT for 2 ms (they do not merge: a handler interrupts another)."""
    until = time.perf_counter_ns() + 2_000_000
    k = 0
    while time.perf_counter_ns() < until and proc.poll() is None:
        proc.send_signal(signal.SIGINT if k % 2 else signal.SIGTERM)
        k += 1
        _busy_wait_ns(20_000)


def _stop_with_signals(tmp_path, send, runs: int = SIGNAL_RUNS, batch: int = SIGNAL_BATCH):
    """Start ``runs`` simulators, ``batch`` at a time; stop each with ``send(proc, run)``."""
    for start in range(0, runs, batch):
        procs = []
        try:
            for k in range(start, min(runs, start + batch)):
                sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sink.bind(('127.0.0.1', 0))
                sink.settimeout(START_TIMEOUT_S)
                summary, record = tmp_path / f'summary{k}.json', tmp_path / f'record{k}.npz'
                proc = subprocess.Popen(
                    SIM + ['--remote', f'127.0.0.1:{sink.getsockname()[1]}', '--cycle-ms', '2',
                           '--summary', str(summary), '--record', str(record)],
                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                procs.append((k, proc, sink, summary, record))
            for _, _, sink, _, _ in procs:
                sink.recv(2048)  # streaming, so the signal handlers are installed
            for k, proc, _, _, _ in procs:
                send(proc, k)
            for k, proc, _, summary, record in procs:
                try:
                    _, err = proc.communicate(timeout=20)
                except subprocess.TimeoutExpired:
                    pytest.fail(f'run {k}: the simulator hung on its stop signals')
                assert proc.returncode == 0, f'run {k}: exit {proc.returncode}: {err}'
                with open(summary, encoding='utf-8') as f:
                    assert json.load(f)['transitions'][-1]['phase'] == 'CLOSING'
                with np.load(record) as rec:
                    assert len(rec['cycle_seq']) > 0
        finally:
            for _, proc, sink, _, _ in procs:
                sink.close()
                if proc.poll() is None:
                    proc.kill()
                    proc.wait(timeout=10)


@pytest.mark.parametrize('first, second', [(signal.SIGINT, signal.SIGINT),
                                           (signal.SIGTERM, signal.SIGINT)],
                         ids=['SIGINT+SIGINT', 'SIGTERM+SIGINT'])
def test_two_signals_at_once_end_cleanly_with_summary_and_record(tmp_path, first, second):
    """A Ctrl-C plus a wrapper forwarding it: no deadlock, exit 0, both files written."""
    _stop_with_signals(tmp_path, _signal_pair(first, second))


def test_a_burst_of_stop_signals_ends_cleanly_with_summary_and_record(tmp_path):
    """Stop signals arriving while the handler and the shutdown run: still a clean exit."""
    _stop_with_signals(tmp_path, _signal_burst, runs=SIGNAL_BATCH)


@pytest.mark.parametrize('args, message', [
    (['--cycle-ms', '0'], '--cycle-ms'),
    (['--cycle-ms', '101'], '--cycle-ms'),
    (['--cycle-ms', '1.5'], '--cycle-ms'),
    (['--remote', '10.1.2.3:49938'], 'not a loopback address'),
    (['--bind', '192.168.0.20:0'], 'not a loopback address'),
    (['--remote', 'krc.example.com:49938'], 'not an IPv4 loopback address'),
    (['--remote', '127.0.0.1'], 'HOST:PORT'),
    (['--drop-cmd', '1.5'], '--drop-cmd'),
    (['--initial-joints-deg', '0', '0', '0'], '--initial-joints-deg'),
    (['--initial-joints-deg', '0', '130', '0', '0', '0', '0', '0'], 'A2 = 130'),
    (['--drives-on-at', '2'], '--drives-on-at needs --drives-off-at'),
    (['--duration-s', '-1'], '--duration-s'),
    (['--nice', '-21'], '--nice -21 is outside -20..19'),
    (['--realtime-priority', '100'], '--realtime-priority 100 is outside 0..99'),
    (['--cpus', 'one'], '--cpus'),
    (['--cpus', '-1'], '--cpus'),
    (['--spin-us', '1001'], '--spin-us'),
])
def test_invalid_arguments_exit_2_with_one_clear_line(args, message):
    """Bad options: exit code 2 and a single error line naming the problem."""
    result = subprocess.run(SIM + args, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('lwr4_fri_sim: error: ') and message in lines[0], lines[0]


def test_cpus_and_spin_options_run_where_and_as_asked(tmp_path):
    """--cpus pins the simulator (said on its first line); --spin-us 0 still keeps time."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(('127.0.0.1', 0))
    cpu = max(os.sched_getaffinity(0))
    try:
        result = subprocess.run(SIM + [
            '--remote', f'127.0.0.1:{sink.getsockname()[1]}', '--cycle-ms', '10',
            '--duration-s', '0.3', '--cpus', str(cpu), '--spin-us', '0',
            '--summary', str(tmp_path / 's.json')], capture_output=True, text=True, timeout=60)
    finally:
        sink.close()
    assert result.returncode == 0, result.stderr
    assert f', CPU {cpu}, ' in result.stderr.splitlines()[0], result.stderr
    summary = json.loads((tmp_path / 's.json').read_text())
    assert 25 <= summary['cycles_sent'] + summary['loop']['overruns'] <= 33
    assert summary['loop']['timer_slack_ns'] == 1000


def test_the_sim_module_constant_runs_the_simulator():
    """SIM_MODULE names the package that ``python -m`` runs as lwr4_fri_sim."""
    assert importlib.util.find_spec(SIM_MODULE + '.__main__') is not None
    result = subprocess.run(SIM + ['--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and result.stdout.startswith('usage: lwr4_fri_sim'), result


def test_in_process_simulator_api(endpoint):
    """RobotSimulator.start/snapshot/stop/summary/recording without a subprocess."""
    config = SimulatorConfig(remote=endpoint.address, cycle_ms=5, quality_hold_s=0.05,
                             record=True)
    with RobotSimulator(config) as sim:
        assert sim.address[0] == '127.0.0.1' and sim.address[1] != 0
        remote = Remote(endpoint)
        remote.start()
        remote.enter_command()
        snap = sim.snapshot()
        assert snap.state == FriState.CMD and snap.phase == KrlPhase.COMMAND
        assert snap.quality >= FriQuality.OK and snap.sessions == 1
        assert len(snap.msr_jnt_pos) == 7 and snap.stats.answer_rate > 0.9
    summary = sim.summary()
    assert summary['sessions'] == 1 and summary['cycles_sent'] >= snap.cycles
    assert sim.snapshot().closed and sim.snapshot().phase == KrlPhase.CLOSING
    rec = sim.recording()
    assert rec['cmd_jnt_pos'].shape[1] == 7 and len(rec['cycle_seq']) == summary['cycles_sent']
    with pytest.raises(RuntimeError, match='once'):
        sim.start()


def test_run_for_with_nobody_answering():
    """run_for streams into the void without failing; quality stays UNACCEPTABLE."""
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(('127.0.0.1', 0))
    try:
        sim = RobotSimulator(SimulatorConfig(remote=sink.getsockname(), cycle_ms=10))
        summary = sim.run_for(0.3)
        sim.stop()
    finally:
        sink.close()
    assert 25 <= summary['cycles_sent'] + summary['loop']['overruns'] <= 33
    assert summary['answered'] == 0
    assert summary['final_quality'] == 'UNACCEPTABLE'
    assert summary['transitions'][-1]['phase'] == 'CLOSING'


def test_commands_are_timed_at_their_arrival_not_when_the_simulator_reads_them():
    """A datagram read 50 ms after it arrived counts from its arrival (kernel timestamp)."""
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender.bind(('127.0.0.1', 0))
    sim = RobotSimulator(SimulatorConfig(remote=sender.getsockname(), cycle_ms=10))
    try:
        assert sim.kernel_timestamps
        sender.sendto(protocol.encode_command(protocol.CommandPacket()), sim.address)
        time.sleep(0.05)
        sim._drain()  # what the cycle does; here 50 ms after the command arrived
        summary = sim.summary()
    finally:
        sim.stop()
        sender.close()
    delay = summary['loop']['read_delay_us']
    assert delay['count'] == 1 and 45_000 <= delay['max'] < 1_000_000, delay
    assert summary['loop']['kernel_timestamps'] is True


def test_latency_includes_the_remote_own_delay(endpoint):
    """A remote that answers 2 ms after each measurement shows 2..3 ms of latency."""
    config = SimulatorConfig(remote=endpoint.address, cycle_ms=5)
    with RobotSimulator(config) as sim:
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:
            msr = endpoint.recv(RECV_TIMEOUT_S)
            assert msr is not None
            time.sleep(0.002)
            endpoint.answer(mirror_joint_position(msr))
    latency = sim.summary()['latency_us']
    assert latency['count'] >= 50 and 2000 <= latency['median'] < 3000, latency

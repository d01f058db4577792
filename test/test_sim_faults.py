# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Fault injection of the KRC simulator: seeded decisions and the emulated network (pure)."""

from lwr4_fri_bridge.sim.faults import FaultConfig, FaultInjector, NetworkEmulator
import pytest


def _decisions(config: FaultConfig, kind: str, n: int = 2000) -> list[bool]:
    injector = FaultInjector(config)
    return [getattr(injector, kind)(1.0) for _ in range(n)]


def test_fractions_are_honoured_and_reproducible():
    """A seeded 20 % drop drops about 20 %, the same way every time."""
    config = FaultConfig(drop_cmd=0.2, seed=11)
    first = _decisions(config, 'drop_command')
    assert first == _decisions(config, 'drop_command')
    assert 0.17 < sum(first) / len(first) < 0.23
    assert first != _decisions(FaultConfig(drop_cmd=0.2, seed=12), 'drop_command')


def test_fault_kinds_use_independent_streams():
    """Enabling duplicates does not change which measurements are dropped."""
    alone = _decisions(FaultConfig(drop_msr=0.1, seed=5), 'drop_measurement')
    injector = FaultInjector(FaultConfig(drop_msr=0.1, duplicate=0.5, seed=5))
    mixed = []
    for _ in range(2000):
        injector.duplicate(1.0)
        mixed.append(injector.drop_measurement(1.0))
    assert mixed == alone


def test_faults_act_only_inside_their_window():
    """Outside [faults_from, faults_until) nothing is dropped or delayed."""
    injector = FaultInjector(FaultConfig(drop_msr=1.0, delay_ms=3.0, faults_from_s=1.0,
                                         faults_until_s=2.0))
    assert not injector.drop_measurement(0.5)
    assert injector.drop_measurement(1.5)
    assert not injector.drop_measurement(2.0)
    assert injector.delay_s(0.5) == 0.0
    assert injector.delay_s(1.5) == pytest.approx(0.003)


def test_jitter_stays_within_bounds_and_never_goes_negative():
    """Delay + uniform jitter lies in [max(0, d - j), d + j]."""
    injector = FaultInjector(FaultConfig(delay_ms=0.2, jitter_ms=0.5, seed=1))
    delays = [injector.delay_s(0.0) for _ in range(1000)]
    assert min(delays) == 0.0 and max(delays) <= 0.7e-3
    assert len(set(delays)) > 100


def test_drives_schedule():
    """Drives are off in [drives_off_at, drives_on_at)."""
    injector = FaultInjector(FaultConfig(drives_off_at_s=1.0, drives_on_at_s=2.0))
    assert [injector.drives_on(t) for t in (0.0, 1.0, 1.5, 2.0)] == [True, False, False, True]
    forever = FaultInjector(FaultConfig(drives_off_at_s=1.0))
    assert not forever.drives_on(100.0)


def test_network_delays_duplicates_and_reorders():
    """Reorder holds one datagram back behind its successor; duplicate sends it twice."""
    net = NetworkEmulator(FaultInjector(FaultConfig(reorder=1.0)))
    net.submit(0, 0.0, b'1')
    assert net.pop_due(10) == []
    net.submit(10, 0.0, b'2')  # at most one is held: 2 goes out, 1 right after it
    assert net.pop_due(10) == [b'2', b'1']
    dup = NetworkEmulator(FaultInjector(FaultConfig(duplicate=1.0, delay_ms=1.0)))
    dup.submit(0, 0.0, b'a')
    assert dup.next_due_ns() == 1_000_000
    assert dup.pop_due(999_999) == []
    assert dup.pop_due(1_000_000) == [b'a', b'a']
    assert (dup.duplicated, dup.delayed) == (1, 1)


def test_dropped_measurements_never_arrive_and_flush_empties():
    """A dropped datagram is counted; flush returns what is still in flight."""
    net = NetworkEmulator(FaultInjector(FaultConfig(drop_msr=1.0)))
    net.submit(0, 0.0, b'x')
    assert net.pop_due(10**9) == [] and net.dropped == 1
    slow = NetworkEmulator(FaultInjector(FaultConfig(delay_ms=50.0)))
    slow.submit(0, 0.0, b'y')
    assert slow.flush() == [b'y'] and slow.next_due_ns() is None


@pytest.mark.parametrize('kwargs, message', [
    ({'drop_msr': 1.5}, '--drop-msr'),
    ({'reorder': -0.1}, '--reorder'),
    ({'delay_ms': -1.0}, '--delay-ms'),
    ({'jitter_ms': float('inf')}, '--jitter-ms'),
    ({'drives_on_at_s': 1.0}, '--drives-on-at needs --drives-off-at'),
    ({'drives_off_at_s': 2.0, 'drives_on_at_s': 1.0}, 'later than'),
    ({'faults_from_s': 2.0, 'faults_until_s': 1.0}, '--faults-until'),
    ({'monitor_at_s': float('nan')}, '--monitor-at'),
])
def test_invalid_fault_options_name_the_option(kwargs, message):
    """Out-of-range fault options raise ValueError naming the CLI option."""
    with pytest.raises(ValueError, match=message):
        FaultConfig(**kwargs)

# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The scheduling helpers: wake-up limit, priority, and where the loop process runs."""

from __future__ import annotations

import os
import struct
import subprocess
import sys

from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.realtime import (CPU_LATENCY_DEVICE, CpuWakeLatency, ISOLATED_PRIORITY,
                                      keep_threads_on, pin_to_cpus, plan_loop_scheduling,
                                      raise_priority)
import pytest


def _current_limit_us() -> int:
    with open(CPU_LATENCY_DEVICE, 'rb') as f:
        return struct.unpack('=i', f.read(4))[0]


def test_wake_latency_is_held_while_open_and_given_back_on_close():
    """Root (as here and in CI) gets the limit; anyone else is told why not."""
    if not os.access(CPU_LATENCY_DEVICE, os.W_OK):
        request = CpuWakeLatency(0)
        assert not request.held and 'cannot open' in request.description
        return
    before = _current_limit_us()
    with CpuWakeLatency(0) as request:
        assert request.held and request.description.startswith('CPU wake-up latency held at 0')
        assert _current_limit_us() == 0
    assert not request.held
    assert _current_limit_us() == before
    request.close()  # idempotent


def test_wake_latency_left_alone_when_asked_or_impossible(tmp_path):
    """-1 touches nothing; a missing device is reported with its path, not raised."""
    assert CpuWakeLatency(-1).description == 'CPU idle states left alone'
    missing = tmp_path / 'no_such_device'
    request = CpuWakeLatency(0, device=str(missing))
    assert not request.held and str(missing) in request.description


@pytest.mark.parametrize('value', [-2, 100_001])
def test_loop_config_refuses_a_wake_latency_out_of_range(value):
    """The setting is checked where it is made."""
    with pytest.raises(ValueError, match='cpu_wake_latency_us'):
        LoopConfig(cpu_wake_latency_us=value)


def test_nice_is_asked_for_without_real_time_priority():
    """raise_priority(0, nice) sets the nice value (checked in a child process)."""
    code = ('import os; from lwr4_fri_bridge.realtime import raise_priority; '
            'print(raise_priority(0, -5)); print(os.getpriority(os.PRIO_PROCESS, 0))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=60).stdout.splitlines()
    if os.geteuid() == 0:
        assert out == ['normal scheduling at nice -5', '-5']
    else:
        assert out[0].startswith('normal priority: nice -5 not permitted')
    assert raise_priority(0) == 'normal priority'


def test_loop_config_refuses_a_nice_value_out_of_range():
    """The nice value must be -20..19."""
    with pytest.raises(ValueError, match='nice 20'):
        LoopConfig(nice=20)


def test_loop_config_refuses_a_cpu_that_is_no_cpu_number():
    """CPU numbers are integers >= 0."""
    with pytest.raises(ValueError, match='cpu_affinity'):
        LoopConfig(cpu_affinity=(1, -1))


def test_auto_isolates_the_loop_from_two_cpus_and_shares_one():
    """>= 2 CPUs: the last one for the loop at SCHED_FIFO, the rest for the node."""
    big = plan_loop_scheduling('auto', cpus=range(8))
    assert (big.mode, big.loop_cpus, big.other_cpus) == ('isolated', (7,), (0, 1, 2, 3, 4, 5, 6))
    assert big.realtime_priority == ISOLATED_PRIORITY
    assert big.describe() == ('isolated: loop process on CPU 7 at SCHED_FIFO 80, the rest '
                              'on CPUs 0,1,2,3,4,5,6')
    two = plan_loop_scheduling('auto', cpus=(0, 1))
    assert (two.mode, two.loop_cpus, two.other_cpus) == ('isolated', (1,), (0,))
    small = plan_loop_scheduling('auto', cpus=(3,))
    assert (small.mode, small.realtime_priority, small.nice) == ('shared', 0, -20)
    assert small.loop_cpus == small.other_cpus == ()
    assert small.describe() == 'shared: loop process on any CPU at nice -20'


def test_explicit_values_override_the_mode():
    """A priority or CPU given is taken as it is; the mode only fills in the rest."""
    plan = plan_loop_scheduling('isolated', cpus=(0, 1), realtime_priority=20, loop_cpu=0)
    assert (plan.loop_cpus, plan.other_cpus, plan.realtime_priority) == ((0,), (1,), 20)
    unprioritised = plan_loop_scheduling('isolated', cpus=(2, 3), realtime_priority=0)
    assert unprioritised.realtime_priority == 0 and unprioritised.loop_cpus == (3,)
    shared = plan_loop_scheduling('shared', cpus=range(8), realtime_priority=20, loop_cpu=3)
    assert (shared.realtime_priority, shared.loop_cpus, shared.other_cpus) == (20, (3,), ())


@pytest.mark.parametrize('kwargs, match', [
    ({'mode': 'fast'}, "'fast' is not one of auto, isolated, shared"),
    ({'loop_cpu': 5}, 'loop CPU 5 is not one of the usable CPUs'),
    ({'mode': 'isolated', 'cpus': (3,)}, 'needs 2 usable CPUs'),
    ({'realtime_priority': 100}, 'outside -1..99'),
])
def test_impossible_scheduling_is_refused_with_the_reason(kwargs, match):
    """Bad values are named; nothing is applied."""
    kwargs.setdefault('cpus', (0, 1))
    with pytest.raises(ValueError, match=match):
        plan_loop_scheduling(**kwargs)


def test_pinning_moves_this_process_and_its_threads():
    """pin_to_cpus and keep_threads_on (checked in a child process with a second thread)."""
    cpu = max(os.sched_getaffinity(0))
    code = ('import os, threading, time\n'
            'from lwr4_fri_bridge.realtime import keep_threads_on, pin_to_cpus\n'
            'stop = threading.Event(); t = threading.Thread(target=stop.wait); t.start()\n'
            f'print(keep_threads_on([{cpu}]))\n'
            'print(sorted(os.sched_getaffinity(t.native_id)))\n'
            f'print(pin_to_cpus([{cpu}]), sorted(os.sched_getaffinity(0)))\n'
            'stop.set()\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=60).stdout.splitlines()
    assert out[0] == f'2 threads kept on CPUs {cpu}'
    assert out[1:] == [f'[{cpu}]', f'CPU {cpu} [{cpu}]']
    assert pin_to_cpus(()) == 'any CPU' and keep_threads_on(()) == 'threads left on any CPU'

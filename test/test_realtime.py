# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""The scheduling helpers: the CPU wake-up limit is held, reported and given back."""

from __future__ import annotations

import os
import struct
import subprocess
import sys

from lwr4_fri_bridge.loop.config import LoopConfig
from lwr4_fri_bridge.realtime import CPU_LATENCY_DEVICE, CpuWakeLatency, raise_priority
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

# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""Test helpers for the pendant: a pendant client beside the test's bridge, keys, waits."""

from __future__ import annotations

import asyncio
import math
import os
from pathlib import Path
import shlex
import subprocess
import sys
import time
from typing import Sequence

from lwr4_fri_bridge.ros.pendant.client import PendantClient
import rclpy
from textual import events

#: Textual's key names of the punctuation the pendant uses, and the characters of named keys.
_KEY_NAMES = {'[': 'left_square_bracket', ']': 'right_square_bracket', '+': 'plus',
              '-': 'minus', ' ': 'space'}
#: Reasons of a failed goal that are the FRI link's (a loaded machine), not the pendant's.
LINK_FAILURES = ('fell back', 'no measurement from the KRC')
_CHARACTERS = {'space': ' ', 'escape': '\x1b', 'enter': '\r', 'tab': '\t'}


def bridge_with_pendant(**bridge_args):
    """Yield a ``test_node.Bridge`` with a pendant client beside it (``.pendant``); close both."""
    from test_node import Bridge
    bridge = Bridge(**bridge_args)
    side = PendantSide()
    bridge.pendant = side.client
    yield bridge
    side.close()
    bridge.close()


class PendantSide:
    """A PendantClient in an rclpy context of its own, its setup read from the node."""

    def __init__(self, ns: str = '') -> None:
        """Create the client and read the node's setup."""
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.client = PendantClient(ns, context=self.context)
        self.client.read_setup(timeout_s=20.0)

    def close(self) -> None:
        """Close the client and its context."""
        self.client.close()
        rclpy.try_shutdown(context=self.context)


async def wait_for(predicate, timeout_s: float = 20.0, period_s: float = 0.05) -> bool:
    """Await until ``predicate()`` holds; False on timeout."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        await asyncio.sleep(period_s)
    return bool(predicate())


async def press(app, *keys: str, gap_s: float = 0.02) -> None:
    """
    Send key events to ``app`` as its terminal driver would, ``gap_s`` apart.

    Not ``Pilot.press``: that waits for the process to be idle after each key, and a
    process with ROS 2 subscriptions never is (2 s per key).
    """
    for key in keys:
        name = _KEY_NAMES.get(key, key)
        char = _CHARACTERS.get(name, key if len(key) == 1 else None)
        event = events.Key(name, char)
        event.set_sender(app)
        app._driver.send_message(event)
        await asyncio.sleep(gap_s)


async def hold_key(app, key: str, seconds: float, first_gap_s: float = 0.3,
                   interval_s: float = 0.033) -> float:
    """
    Press ``key`` as a held key in a terminal: one event, a gap, then repeats.

    :return: when the last event was sent (monotonic s)
    """
    await press(app, key, gap_s=first_gap_s)
    end = time.monotonic() + seconds - first_gap_s
    last = time.monotonic()
    while time.monotonic() < end:
        last = time.monotonic()
        await press(app, key, gap_s=interval_s)
    return last


async def at_rest(client: PendantClient, window_s: float = 0.4, tol_rad: float = 1e-6,
                  timeout_s: float = 20.0) -> tuple[float, ...]:
    """Await until the measured joints stay within ``tol_rad`` for ``window_s``; return them."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        before = client.joints()
        await asyncio.sleep(window_s)
        after = client.joints()
        if before and after and max(abs(a - b) for a, b in zip(before, after)) <= tol_rad:
            return after
    raise AssertionError('the arm did not come to rest')


def degrees(joints) -> list[float]:
    """Return joint angles in degrees."""
    return [math.degrees(v) for v in joints]


async def goal_done(client: PendantClient, after_stamp: int, timeout_s: float = 60.0,
                    attempts: int = 5) -> dict:
    """
    Await the end of the pendant's goal sent after ``after_stamp``; again on a fallback.

    A fallback or a link timeout (missed answers, a stalled vCPU on a loaded 2-core
    machine) is the link's, not the pendant's: the goal goes again to the same target, as
    a user would press Go again.
    :return: the final ``~/motion_status`` values
    """
    assert await wait_for(lambda: client.last_stamp != after_stamp, timeout_s), 'no goal sent'
    for attempt in range(attempts):
        stamp = str(client.last_stamp)

        def ended() -> bool:
            status = client.status()
            return (status.get('last_goal_stamp_ns') == stamp
                    and status.get('last_outcome') in ('SUCCEEDED', 'FAILED', 'CANCELLED',
                                                       'REFUSED'))
        assert await wait_for(ended, timeout_s), client.status()
        status = client.status()
        link_failure = any(why in status.get('last_reason', '') for why in LINK_FAILURES)
        if not link_failure or attempt == attempts - 1:
            return status
        await asyncio.to_thread(client.resend_last_goal)
    return client.status()


class TmuxPendant:
    """``lwr4_pendant`` in a real terminal: a private tmux server, screen read back as text."""

    def __init__(self, args: Sequence[str] = (), size: tuple[int, int] = (80, 24)) -> None:
        """Start the pendant in a detached tmux session of ``size`` (columns, rows)."""
        self.server = f'lwr4_pendant_test_{os.getpid()}'
        env = ' '.join(f'{k}={shlex.quote(os.environ[k])}' for k in
                       ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'PYTHONPATH')
                       if k in os.environ)
        command = (f'env {env} {shlex.quote(sys.executable)} -m lwr4_fri_bridge.ros.pendant.cli '
                   + ' '.join(shlex.quote(a) for a in args)
                   + '; echo "pendant exited $?"; sleep 30')
        self._tmux('new-session', '-d', '-s', 'pendant', '-x', str(size[0]), '-y', str(size[1]),
                   command)

    def _tmux(self, *args: str) -> str:
        return subprocess.run(['tmux', '-L', self.server, *args], check=True,
                              capture_output=True, text=True, timeout=10).stdout

    def screen(self) -> str:
        """Return the screen as text."""
        return self._tmux('capture-pane', '-p', '-t', 'pendant')

    def keys(self, *keys: str) -> None:
        """Type each of ``keys`` (tmux's names: ``Space``, ``Escape``, ``C-c``, ``Enter``)."""
        self._tmux('send-keys', '-t', 'pendant', '--', *keys)

    def pendant_pid(self) -> int | None:
        """Return the pid of the pendant process in the pane (None once it has ended)."""
        shell = self._tmux('list-panes', '-t', 'pendant', '-F', '#{pane_pid}').split()[0]
        children = Path(f'/proc/{shell}/task/{shell}/children')
        pids = children.read_text().split() if children.exists() else []
        return int(pids[0]) if pids else None

    def close(self) -> None:
        """End the tmux server and everything in it."""
        subprocess.run(['tmux', '-L', self.server, 'kill-server'], capture_output=True,
                       timeout=10)

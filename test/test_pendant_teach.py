# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant's teach keys end to end: its App headless, the node and a pushed simulator real.

``h`` and ``z`` switch ``control_mode`` (shown on the teach line, a refusal on the notice
line), ``k``/``u``/``l`` record, replay and clear the node's waypoints, ``d`` captures a
demonstration while the test pushes the arm in hand guiding, ``y`` replays it. Judged by
the node's state and the measured joints.
"""

from __future__ import annotations

import asyncio

from lwr4_fri_bridge.ros.pendant.app import PendantApp
from lwr4_fri_bridge.ros.pendant.teach_panel import MODES, next_mode
import numpy as np
from pendant_helpers import at_rest, bridge_with_pendant, press, wait_for
import pytest
from textual.widgets import Static

SIZE = (80, 24)
PUSH_NM = (2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
#: (fraction of PUSH_NM, then wait until A1 moved this far, rad): a push that rises and
#: falls in steps, so that its replay is not refused for the jerk of a torque step.
PUSH_PROFILE = ((0.25, 0.0), (0.5, 0.004), (0.75, 0.008), (1.0, 0.012), (1.0, 0.05),
                (0.75, 0.054), (0.5, 0.058), (0.25, 0.062), (0.0, 0.0))
#: A replay ends at the last sample (or waypoint) within this, rad.
END_TOLERANCE_RAD = 2e-4


@pytest.fixture(scope='module')
def bridge():
    """Start the pushable simulator, the node and a pendant client beside them."""
    yield from bridge_with_pendant(pushable=True)


def _text(app: PendantApp, widget_id: str) -> str:
    return str(app.query_one(f'#{widget_id}', Static).render())


def test_next_mode_steps_through_the_modes():
    """The z key goes position -> joint -> Cartesian impedance -> hand guiding -> position."""
    assert [next_mode(m) for m in MODES] == list(MODES[1:]) + [MODES[0]]
    assert next_mode(None) == 'position'


async def _in_mode(client, mode: str) -> bool:
    def ready() -> bool:
        status = client.status()
        return (status.get('control_mode') == mode and status.get('state') == 'COMMAND'
                and status.get('motion') == 'IDLE')
    return await wait_for(ready, 60.0)


async def _succeeded(client, goal: str) -> bool:
    return await wait_for(lambda: client.status().get('last_goal') == goal
                          and client.status().get('last_outcome') == 'SUCCEEDED', 120.0)


def test_teach_keys_switch_modes_record_and_replay_a_demonstration(bridge):
    """Hand guide with h, record with k, capture with d while pushed, replay with y and u."""
    client = bridge.pendant

    async def body(app):
        await at_rest(client)
        assert await wait_for(lambda: 'mode position' in _text(app, 'teach'))
        await press(app, 'h')
        assert await _in_mode(client, 'hand_guiding'), client.status()
        assert await wait_for(lambda: 'mode hand_guiding' in _text(app, 'teach'))
        await press(app, 'l')
        assert await wait_for(lambda: 'waypoints cleared' in _text(app, 'notice'))
        await press(app, 'k')
        assert await wait_for(lambda: 'teach/record: waypoint 1:' in _text(app, 'notice'))
        first = np.array(client.joints())
        await press(app, 'd')
        assert await wait_for(lambda: 'CAPTURING' in _text(app, 'teach'))
        for level, moved in PUSH_PROFILE:  # the torque rises and falls as a hand's
            await asyncio.to_thread(bridge.pusher.apply_load,
                                    joint_torque=tuple(level * t for t in PUSH_NM))
            assert await wait_for(lambda: client.joints()[0] - first[0] > moved, 30.0)
        last = np.array(await at_rest(client, tol_rad=1e-5, timeout_s=30.0))
        await press(app, 'k')
        assert await wait_for(lambda: 'teach/record: waypoint 2:' in _text(app, 'notice'))
        await press(app, 'd')
        assert await wait_for(lambda: 'teach/demonstration: demonstration: '
                              in _text(app, 'notice'))
        assert await wait_for(lambda: 'demo off' in _text(app, 'teach'))
        await press(app, 'y')
        assert await wait_for(lambda: 'refused in hand_guiding' in _text(app, 'notice'))
        await press(app, 'h')
        assert await _in_mode(client, 'position'), client.status()
        await press(app, 'u')  # the node's waypoints: back to the first, then the last
        assert await _succeeded(client, 'teach/replay'), client.status()
        np.testing.assert_allclose(await at_rest(client), last, atol=END_TOLERANCE_RAD)
        await press(app, 'y')
        assert await wait_for(lambda: client.status().get('active_goal')
                              == 'teach/replay_demonstration', 30.0), client.status()
        await press(app, 'z')  # refused while the replay runs, the reason on the notice
        assert await wait_for(lambda: 'is running' in _text(app, 'notice')), \
            _text(app, 'notice')
        assert await _succeeded(client, 'teach/replay_demonstration'), client.status()
        np.testing.assert_allclose(await at_rest(client), last, atol=END_TOLERANCE_RAD)
        await press(app, 'z')
        assert await _in_mode(client, 'joint_impedance'), client.status()
        assert await wait_for(lambda: 'mode joint_impedance' in _text(app, 'teach'))
        await press(app, 'h')
        assert await _in_mode(client, 'hand_guiding'), client.status()
        await press(app, 'h')
        assert await _in_mode(client, 'position'), client.status()

    async def main():
        app = PendantApp(client)
        async with app.run_test(size=SIZE):
            assert await wait_for(lambda: client.joints() is not None)
            await body(app)
            await press(app, 'space')
    asyncio.run(main())

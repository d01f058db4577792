# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The pendant end to end: its App headless (textual's run_test), the simulator and node real.

Keys arrive as a terminal sends them (one event, the repeat delay, then repeats); the arm
is judged by the joints the node measures, never by wall-clock limits. A goal that a KRC
fallback ended (missed answers on a loaded machine) is sent again, as a user would.
"""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys

from lwr4_fri_bridge.ros.pendant import view
from lwr4_fri_bridge.ros.pendant.app import PendantApp
from lwr4_fri_bridge.ros.pendant.cli import stop_if_ours
from lwr4_fri_bridge.ros.pendant.goals import kuka_distance
from pendant_helpers import (at_rest, bridge_with_pendant, degrees, goal_done, hold_key,
                             LINK_FAILURES, PendantSide, press, TmuxPendant, wait_for)
from process_helpers import running
import pytest
from test_node import Bridge
from textual.widgets import Input, Static

SIZE = (80, 24)
#: How often a replay goes again when the link failed it (a fallback, a link timeout).
ATTEMPTS = 5
#: Where the Cartesian tests start, deg: the TCP 0.66 m from the base, far from any limit.
START_DEG = (0, 40, 0, -80, 0, 50, 0)
NAMES = ('A1', 'A2', 'E1', 'A3', 'A4', 'A5', 'A6')


@pytest.fixture(scope='module')
def bridge():
    """Start the simulator, the node and a pendant client beside them."""
    yield from bridge_with_pendant()


def _text(app: PendantApp, widget_id: str) -> str:
    return str(app.query_one(f'#{widget_id}', Static).render())


def _run(bridge, body) -> None:
    """Run ``body(app)`` in the pendant App, headless at 80x24, then stop."""
    async def main():
        app = PendantApp(bridge.pendant)
        async with app.run_test(size=SIZE):
            assert await wait_for(lambda: bridge.pendant.joints() is not None)
            await body(app)
            await press(app, 'space')
    asyncio.run(main())


async def _start_at(app, bridge, joints_deg=START_DEG) -> None:
    """Move to a pose well inside the reach first: the earlier tests left the arm anywhere."""
    before = await _enter_goal(app, 'j', ' '.join(map(str, joints_deg)))
    assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
    await at_rest(bridge.pendant)


async def _entry(app, *keys: str) -> Input:
    """Press ``keys`` that open the entry; return it once it has the focus."""
    await press(app, *keys)
    entry = app.query_one('#goal', Input)
    assert await wait_for(lambda: entry.has_focus), 'the entry did not open'
    return entry


async def _enter_goal(app, panel_key: str, text: str) -> int:
    """Open the goal entry in a panel, type ``text``, Go; return the stamp before it."""
    before = app.client.last_stamp
    entry = await _entry(app, panel_key, 'g')
    entry.value = text
    await press(app, 'enter')
    return before


def test_live_view_shows_joints_pose_link_and_motion(bridge):
    """The view shows the measured joints, the TCP in base and world, the FRI link."""
    async def body(app):
        await at_rest(bridge.pendant)
        assert await wait_for(lambda: 'answers' in _text(app, 'top'))
        await asyncio.sleep(0.3)
        text = _text(app, 'joints')
        for name, deg in zip(NAMES, degrees(bridge.pendant.joints())):
            assert f'{name} {deg:+8.2f}' in text, (name, deg, text)
        top = _text(app, 'top')
        assert 'FRI MON' in top or 'FRI CMD' in top, top
        assert 'override 100 %' in top and 'tool flange' in top, top
        live = bridge.pendant.live()
        pose = _text(app, 'pose')
        assert f'X{live.tcp_base[0]:+8.1f}' in pose and f'Z{live.tcp_world[2]:+8.1f}' in pose
        assert await wait_for(lambda: _text(app, 'message')
                              == view.outcome_line(bridge.pendant.status())[0])
    _run(bridge, body)


def test_held_joint_key_jogs_that_joint_and_stops_after_the_last_key(bridge):
    """Holding 2 turns A1 up, nothing else; the arm stops soon after the last repeat."""
    async def body(app):
        start = await at_rest(bridge.pendant)
        await hold_key(app, '2', 1.2)
        at_last_key = bridge.pendant.joints()
        end = await at_rest(bridge.pendant)
        moved = [math.degrees(b - a) for a, b in zip(start, end)]
        # 10 % of 112.5 deg/s for 1.2 s, less the wait for command mode (the first goal)
        assert moved[0] > 1.0, moved
        assert all(abs(m) < 1e-3 for m in moved[1:]), moved
        after = math.degrees(end[0] - at_last_key[0])
        assert 0.0 <= after < 0.5 * moved[0], (after, moved)
        assert await wait_for(lambda: bridge.pendant.status().get('motion') == 'IDLE')
    _run(bridge, body)


def test_jog_does_not_stutter_before_the_first_repeat(bridge):
    """Between a key's first event and its first repeat, the joint keeps moving."""
    async def body(app):
        start = await at_rest(bridge.pendant)
        await hold_key(app, '2', 0.5)      # in command mode, the ramp learnt
        for _ in range(ATTEMPTS):  # again if a link failure ended the jog
            await at_rest(bridge.pendant)
            await press(app, '1', gap_s=0.0)
            samples = []
            for _ in range(10):  # 0.4 s of the 0.55 s before a first repeat is expected
                await asyncio.sleep(0.04)
                samples.append(bridge.pendant.joints()[0])
            await press(app, 'space')
            if not any(why in bridge.pendant.status().get('last_reason', '')
                       for why in LINK_FAILURES):
                break
        steps = [b - a for a, b in zip(samples, samples[1:])]
        assert all(s < 0 for s in steps[1:]), degrees(steps)  # moving down all the way
        assert (await at_rest(bridge.pendant))[0] < start[0] + math.radians(20)
    _run(bridge, body)


def test_joint_step_moves_exactly_one_step(bridge):
    """In step mode one press of 4 moves A2 by 1 deg; after ] a press of 3, -5 deg."""
    async def body(app):
        start = await at_rest(bridge.pendant)
        before = bridge.pendant.last_stamp
        await press(app, 't', '4')
        assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
        mid = await at_rest(bridge.pendant)
        assert math.degrees(mid[1] - start[1]) == pytest.approx(1.0, abs=1e-3)
        before = bridge.pendant.last_stamp
        await press(app, ']', '3')
        assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
        end = await at_rest(bridge.pendant)
        assert math.degrees(end[1] - start[1]) == pytest.approx(-4.0, abs=1e-3)
        assert all(abs(a - b) < 1e-6 for i, (a, b) in enumerate(zip(start, end)) if i != 1)
        assert await wait_for(lambda: 'step 5 deg' in _text(app, 'panel'))
    _run(bridge, body)


def test_typed_joint_goal_is_reached_and_sets_the_speed(bridge):
    """The key g opens the entry with the joints; typed angles and Enter reach them."""
    async def body(app):
        await at_rest(bridge.pendant)
        entry = await _entry(app, 'g')
        assert len(entry.value.split()) == 7, entry.value
        await press(app, 'escape')
        target = [10, 20, 0, -45, 5, 30, 15]
        before = await _enter_goal(app, 'j', ' '.join(map(str, target)) + ' 50%')
        assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
        reached = degrees(await at_rest(bridge.pendant))
        assert reached == pytest.approx(target, abs=1e-3)
        assert await wait_for(lambda: 'joint_command reached' in _text(app, 'message'))
        assert bridge.pendant.override() == pytest.approx(0.5)
        await press(app, '+', '+', '+', '+', '+', '+')
        assert await wait_for(lambda: bridge.pendant.override() == pytest.approx(1.0))
        assert await wait_for(lambda: 'override 100 %' in _text(app, 'top'))
    _run(bridge, body)


def test_cartesian_jog_moves_the_tcp_along_the_keyed_axis(bridge):
    """In the Cartesian panel, holding 6 raises the TCP in Z; X and Y stay."""
    async def body(app):
        await _start_at(app, bridge)
        before = bridge.pendant.live().tcp_base
        await press(app, 'c')
        await hold_key(app, '6', 1.0)
        await at_rest(bridge.pendant)
        after = bridge.pendant.live().tcp_base
        assert after[2] - before[2] > 5.0, (before, after)   # 50 mm/s for ~1 s
        assert abs(after[0] - before[0]) < 0.5 and abs(after[1] - before[1]) < 0.5
        assert await wait_for(lambda: 'CARTESIAN jog in base' in _text(app, 'panel'))
    _run(bridge, body)


def test_cartesian_step_in_tool_frame_and_typed_lin_goal_are_reached(bridge):
    """A tool-frame step keeps the orientation; a typed LIN goal in base is reached."""
    async def body(app):
        await _start_at(app, bridge)
        start = bridge.pendant.live().tcp_base
        before = bridge.pendant.last_stamp
        await press(app, 'c', 'b', 't', ']', ']', '2')    # step 10 mm along tool +X
        assert await wait_for(lambda: 'CARTESIAN jog in tool, step 10 mm' in _text(app, 'panel'))
        assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
        await at_rest(bridge.pendant)
        stepped = bridge.pendant.live().tcp_base
        dist, turn = kuka_distance(stepped, start)
        assert dist == pytest.approx(10.0, abs=0.05) and turn < 0.01, (dist, turn)
        target = [stepped[0] - 30.0, stepped[1] + 20.0, stepped[2] - 10.0, *stepped[3:]]
        before = await _enter_goal(app, 'c', ' '.join(f'{v:.3f}' for v in target)
                                   + ' base lin')
        assert (await goal_done(bridge.pendant, before))['last_goal'] == 'move_linear'
        assert bridge.pendant.status()['last_outcome'] == 'SUCCEEDED'
        await at_rest(bridge.pendant)
        dist, turn = kuka_distance(bridge.pendant.live().tcp_base, target)
        assert dist < 0.1 and turn < 0.01, (dist, turn)
        assert await wait_for(lambda: 'move_linear reached' in _text(app, 'message'))
    _run(bridge, body)


def test_a_refused_goal_shows_its_reason(bridge):
    """An unreachable pose is refused, the reason on the screen; a bad entry says why."""
    async def body(app):
        start = await at_rest(bridge.pendant)
        await _enter_goal(app, 'c', '5000 0 300 0 90 0 base ptp')
        assert await wait_for(lambda: 'move_to_pose REFUSED: ' in _text(app, 'message'))
        message = _text(app, 'message')
        assert 'out of reach' in message, message
        assert await wait_for(lambda: 'refused' in _text(app, 'notice'))
        assert (await at_rest(bridge.pendant)) == pytest.approx(start, abs=1e-9)
        await _enter_goal(app, 'c', '1 2 3')
        assert await wait_for(lambda: 'needs 6 numbers' in _text(app, 'notice'))
        await press(app, 'escape')
        assert await wait_for(lambda: not app.query_one('#goal', Input).has_focus)
    _run(bridge, body)


def test_space_stops_a_goal_and_leaving_stops_what_the_pendant_started(bridge):
    """Space stops a running goal; after quitting, stop_if_ours stops the pendant's goal."""
    start = []

    async def body(app):
        start.extend(await at_rest(bridge.pendant))
        far = degrees(start)[:6] + [degrees(start)[6] + 90.0]
        await _enter_goal(app, 'j', ' '.join(f'{d:.2f}' for d in far) + ' 10%')
        assert await wait_for(lambda: bridge.pendant.joints()[6] - start[6] > math.radians(1))
        await press(app, 'space')
        end = await at_rest(bridge.pendant)
        assert 1.0 < math.degrees(end[6] - start[6]) < 80.0, degrees(end)
        assert await wait_for(lambda: bridge.pendant.status().get('last_outcome')
                              == 'CANCELLED')
        await _enter_goal(app, 'j', ' '.join(f'{d:.2f}' for d in degrees(start)))
        assert await wait_for(lambda: bridge.pendant.moving_for_us())
        await press(app, 'ctrl+c')
    _run(bridge, body)
    stop_if_ours(bridge.pendant)

    async def after():
        assert await wait_for(lambda: not bridge.pendant.moving_for_us())
        end = await at_rest(bridge.pendant)
        assert abs(end[6] - start[6]) > math.radians(1.0)  # stopped short of the goal
        await asyncio.to_thread(bridge.pendant.set_parameter, 'speed_override', 1.0)
    asyncio.run(after())


def test_waypoints_recorded_replayed_ptp_and_lin_saved_and_loaded(bridge, tmp_path):
    """Record three poses, replay them PTP and LIN (each reached in order), save, load."""
    async def body(app):
        poses = ([5, 30, 0, -60, 0, 60, 0], [-10, 40, 0, -50, 10, 50, 20],
                 [15, 25, 0, -70, -10, 70, -20])
        for i, target in enumerate(poses):
            before = await _enter_goal(app, 'j', ' '.join(map(str, target)))
            assert (await goal_done(bridge.pendant, before))['last_outcome'] == 'SUCCEEDED'
            await at_rest(bridge.pendant)
            await press(app, 'a')
            assert await wait_for(lambda n=i: len(app.waypoints.points) == n + 1)
        (await _entry(app, 'up', 'i')).value = 'middle'
        await press(app, 'enter')
        assert await wait_for(lambda: app.waypoints.selected_name() == 'middle')
        assert [p.name for p in app.waypoints.points.points] == ['P1', 'middle', 'P3']
        for mode_keys, kind in (((), 'PTP'), (('m',), 'LIN')):
            before = bridge.pendant.last_stamp
            await press(app, *mode_keys)
            for _ in range(ATTEMPTS):  # again if the link failed it, as a user would
                await at_rest(bridge.pendant)           # LIN starts from rest only
                app.notice('')
                await press(app, 'v')
                assert await wait_for(lambda: ' done: ' in _text(app, 'notice')
                                      or 'stopped' in _text(app, 'notice'), 120.0)
                if not any(why in _text(app, 'notice') for why in LINK_FAILURES):
                    break
            assert f'replay {kind} done: 3 waypoints reached' in _text(app, 'notice')
            assert bridge.pendant.last_stamp != before
            reached = degrees(await at_rest(bridge.pendant))
            assert reached == pytest.approx(poses[2], abs=1e-3), (kind, reached)
        path = tmp_path / 'points.yaml'
        (await _entry(app, 's')).value = str(path)
        await press(app, 'enter')
        assert await wait_for(lambda: path.exists())
        await press(app, 'x', 'x')
        assert await wait_for(lambda: len(app.waypoints.points) == 1)
        assert [p.name for p in app.waypoints.points.points] == ['P1']
        assert (await _entry(app, 'o')).value == str(path)
        await press(app, 'enter')
        assert await wait_for(lambda: len(app.waypoints.points) == 3)
        assert [p.name for p in app.waypoints.points.points] == ['P1', 'middle', 'P3']
        assert await wait_for(lambda: 'middle' in _text(app, 'waypoints'))
    _run(bridge, body)


def test_in_a_real_terminal_keys_move_the_arm_and_ctrl_c_stops_it(bridge):
    """The pendant in tmux at 80x24: the screen reads back, held keys jog, ctrl+c stops."""
    async def body():
        term = TmuxPendant()
        try:
            assert await wait_for(lambda: 'answers' in term.screen() and 'A6' in term.screen(),
                                  60.0), term.screen()
            screen = term.screen()
            assert 'base' in screen and 'world' in screen and 'JOINT jog' in screen, screen
            assert 'top' in screen and 'side' in screen, screen
            start = await at_rest(bridge.pendant)
            for _ in range(ATTEMPTS):  # again if a link failure ended the jog
                for _ in range(40):                      # a held key: repeats every 30 ms
                    term.keys('w')
                    await asyncio.sleep(0.03)
                end = await at_rest(bridge.pendant)
                if (math.degrees(end[6] - start[6]) > 0.5 or not any(
                        why in bridge.pendant.status().get('last_reason', '')
                        for why in LINK_FAILURES)):
                    break
            assert math.degrees(end[6] - start[6]) > 0.5, degrees(end)   # w: A6 plus
            assert all(abs(a - b) < 1e-6 for a, b in list(zip(start, end))[:6])
            await asyncio.sleep(0.3)
            assert f'A6 {math.degrees(end[6]):+8.2f}' in term.screen(), term.screen()
            far = degrees(end)[:6] + [degrees(end)[6] + 120.0]
            term.keys('g')
            await asyncio.sleep(1.0)                 # a user looks at the entry first
            term.keys('C-u')                         # clears it (textual's Input)
            await asyncio.sleep(0.5)
            term.keys(' '.join(f'{d:.2f}' for d in far) + ' 10%')
            assert await wait_for(lambda: '10%' in term.screen()), term.screen()
            term.keys('Enter')
            assert await wait_for(lambda: bridge.pendant.joints()[6] - end[6]
                                  > math.radians(1.0), 30.0), term.screen()
            term.keys('C-c')
            assert await wait_for(lambda: 'pendant exited 0' in term.screen(), 30.0), \
                term.screen()
            stopped = await at_rest(bridge.pendant)
            assert math.degrees(stopped[6] - end[6]) < 110.0   # stopped short of the goal
            reason = bridge.pendant.status().get('last_reason', '')
            if not any(why in reason for why in LINK_FAILURES):  # else it ended by itself
                assert 'lwr4_pendant: stop succeeded' in term.screen(), (term.screen(), reason)
        finally:
            term.close()
        await asyncio.to_thread(bridge.pendant.set_parameter, 'speed_override', 1.0)
    asyncio.run(body())


def test_a_closed_terminal_ends_the_pendant(bridge):
    """The terminal goes away under the pendant (tmux killed): the pendant process ends."""
    async def body():
        term = TmuxPendant()
        try:
            assert await wait_for(lambda: 'answers' in term.screen(), 60.0), term.screen()
            pid = term.pendant_pid()
            assert pid is not None
        finally:
            term.close()
        assert await wait_for(lambda: not running(pid), 15.0), \
            f'lwr4_pendant {pid} still runs after its terminal closed'
    asyncio.run(body())


def test_the_pendant_drives_a_node_in_another_namespace():
    """With --ns /left the pendant shows and jogs that arm; no node there: exit 5, why."""
    left = Bridge(namespace='/left')
    side = PendantSide('/left')
    try:
        async def body():
            app = PendantApp(side.client)
            async with app.run_test(size=SIZE):
                assert await wait_for(lambda: side.client.joints() is not None)
                start = await at_rest(side.client)
                await hold_key(app, '8', 1.0)                  # A4 plus
                end = await at_rest(side.client)
                assert math.degrees(end[4] - start[4]) > 1.0, degrees(end)
                assert await wait_for(lambda: 'answers' in _text(app, 'top'))
        asyncio.run(body())
    finally:
        side.close()
        left.close()
    result = subprocess.run([sys.executable, '-m', 'lwr4_fri_bridge.ros.pendant.cli', '--ns',
                             '/nobody'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 5, result
    assert "the bridge node '/nobody/lwr4_fri_bridge' does not offer" in result.stderr

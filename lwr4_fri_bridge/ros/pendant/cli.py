# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
``lwr4_pendant``: the teach pendant's command line.

Examples::

    lwr4_pendant                 # the bridge node /lwr4_fri_bridge
    lwr4_pendant --ns /left      # the one in namespace /left
    lwr4_pendant --keys          # print the key map

Leaving it (ctrl+c, ctrl+q, SIGTERM, a closed terminal) stops any motion it started.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading

from lwr4_fri_bridge.ros.move_cli import MoveError
from lwr4_fri_bridge.ros.pendant.jog_hold import FIRST_HOLD_S, JogHold
from lwr4_fri_bridge.ros.pendant.keys import key_map_text
import rclpy


def build_parser() -> argparse.ArgumentParser:
    """Return the command-line parser."""
    parser = argparse.ArgumentParser(prog='lwr4_pendant', description=__doc__.strip().split(
        '\n')[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='keys:\n' + key_map_text())
    parser.add_argument('--ns', default='', help="the bridge node's namespace (e.g. /left)")
    parser.add_argument('--node', default='lwr4_fri_bridge', help="the bridge node's name")
    parser.add_argument('--jog-speed', type=float, default=10.0,
                        help='jog speed, percent of the limits (then times the override)')
    parser.add_argument('--repeat-delay', type=float, default=FIRST_HOLD_S,
                        help="the terminal's key repeat delay, s, until it is measured "
                        '(how long a first key press counts as held)')
    parser.add_argument('--waypoints', default='lwr4_waypoints.yaml',
                        help='the waypoints file that s (save) and o (load) offer')
    parser.add_argument('--keys', action='store_true', help='print the key map and exit')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point: run the pendant until the user leaves it."""
    args = build_parser().parse_args(argv)
    if args.keys:
        print(key_map_text())
        return 0
    if not 1.0 <= args.jog_speed <= 100.0:
        build_parser().error(f'--jog-speed {args.jog_speed:g} is outside 1..100 percent')
    from lwr4_fri_bridge.ros.pendant.app import PendantApp  # textual: the pendant extra
    from lwr4_fri_bridge.ros.pendant.client import PendantClient
    rclpy.init()
    client = PendantClient(args.ns, args.node)
    try:
        try:
            client.read_setup()
        except MoveError as err:
            print(f'lwr4_pendant: {err}', file=sys.stderr)
            return 5
        app = PendantApp(client, args.jog_speed / 100.0,
                         JogHold(first_hold_s=args.repeat_delay), args.waypoints)
        for sig in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, lambda signum, _frame: _leave(app, client, signum))
        app.run()
        return 0
    except KeyboardInterrupt:
        return 130
    finally:
        stop_if_ours(client)
        client.close()
        rclpy.try_shutdown()


#: How long the pendant may take to close after SIGTERM or SIGHUP before it is ended, s.
LEAVE_WITHIN_S = 8.0


def _leave(app, client, signum: int) -> None:
    """
    Close the App on SIGTERM or SIGHUP, and make sure the process ends even if it cannot.

    A terminal that went away can leave the App unable to finish its own exit; after
    :data:`LEAVE_WITHIN_S` a watchdog stops what the pendant started and ends the process.
    """
    def _end() -> None:
        stop_if_ours(client)
        os._exit(128 + signum)
    watchdog = threading.Timer(LEAVE_WITHIN_S, _end)
    watchdog.daemon = True
    watchdog.start()
    app.exit()


def stop_if_ours(client) -> None:
    """Stop the arm if it runs a goal or jog this pendant started; never raises."""
    try:
        if client.moving_for_us():
            print(f'lwr4_pendant: {client.stop()}', file=sys.stderr)
    except MoveError as err:
        print(f'lwr4_pendant: could not stop the arm: {err}', file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())

# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The ``lwr4_fri_sim`` command line: options, the run in the foreground and its exit codes.

The options are documented in ``msg_docs/simulator.md``; :func:`config_from_args` turns
them into a :class:`~lwr4_fri_bridge.sim.config.SimulatorConfig`, :func:`main` runs a
:class:`~lwr4_fri_bridge.sim.simulator.RobotSimulator` until SIGINT/SIGTERM or
``--duration-s`` and writes ``--summary`` and ``--record``. Also ``python -m
lwr4_fri_bridge.sim``.
"""

from __future__ import annotations

import argparse
import gc
import math
import signal
import sys
from typing import Callable

from lwr4_fri_bridge.realtime import pin_to_cpus, raise_priority
from lwr4_fri_bridge.sim.config import (DEFAULT_INITIAL_JOINTS_DEG, MAX_CYCLE_MS, MIN_CYCLE_MS,
                                        parse_host_port, SimulatorConfig)
from lwr4_fri_bridge.sim.faults import FaultConfig
from lwr4_fri_bridge.sim.loads import parse_push, parse_push_wrench
from lwr4_fri_bridge.sim.simulator import RobotSimulator

_PROG = 'lwr4_fri_sim'
#: SIGINT and SIGTERM ask the run loop to stop (the handler only sets a flag).
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print ``lwr4_fri_sim: error: message`` and exit with 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def _host_port(text: str) -> tuple[str, int]:
    try:
        return parse_host_port(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _fraction(text: str) -> float:
    value = _finite(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f'{text} is outside 0..1')
    return value


def _parsed(text: str, kind: type, what: str) -> float | int:
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not {what}') from None


def _finite(text: str) -> float:
    value = _parsed(text, float, 'a number')
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r} is not finite')
    return value


def _cycle(text: str) -> int:
    value = _parsed(text, int, 'an integer')
    if not MIN_CYCLE_MS <= value <= MAX_CYCLE_MS:
        raise argparse.ArgumentTypeError(f'{value} is outside {MIN_CYCLE_MS}..{MAX_CYCLE_MS}')
    return value


def _typed(parse: Callable[[str], object]) -> Callable[[str], object]:
    """Turn a parser's ValueError into an argparse error."""
    def parsed(text: str) -> object:
        try:
            return parse(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    return parsed


def _cpus(text: str) -> tuple[int, ...]:
    try:
        cpus = tuple(sorted({int(part) for part in text.split(',')}))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a list of CPU numbers') from None
    if not cpus or cpus[0] < 0:
        raise argparse.ArgumentTypeError(f'{text!r} is not a list of CPU numbers')
    return cpus


def _spin(text: str) -> int:
    value = _parsed(text, int, 'an integer')
    if not 0 <= value <= 1000:
        raise argparse.ArgumentTypeError(f'{value} is outside 0..1000')
    return value


def build_parser() -> argparse.ArgumentParser:
    """Return the ``lwr4_fri_sim`` argument parser."""
    p = _Parser(prog=_PROG, description='Simulated KUKA KRC2lr speaking FRI 1.0 over UDP '
                '(loopback unless --allow-non-loopback). See msg_docs/simulator.md.')
    p.add_argument('--remote', type=_host_port, default=('127.0.0.1', 49938),
                   metavar='HOST:PORT', help='where measurements go (default 127.0.0.1:49938)')
    p.add_argument('--bind', type=_host_port, default=('127.0.0.1', 0), metavar='HOST:PORT',
                   help="the KRC's own address (default 127.0.0.1:0, a free port)")
    p.add_argument('--cycle-ms', type=_cycle, default=1, metavar='N',
                   help='FRI cycle, integer 1..100 ms (default 1)')
    p.add_argument('--duration-s', type=_finite, default=None, metavar='S',
                   help='stop after S seconds (default: until SIGINT/SIGTERM)')
    p.add_argument('--initial-joints-deg', type=_finite, nargs=7, default=None,
                   metavar='DEG', help='start pose A1 A2 E1 A3 A4 A5 A6, deg (default '
                   + ' '.join(f'{v:g}' for v in DEFAULT_INITIAL_JOINTS_DEG) + ')')
    p.add_argument('--realtime-priority', type=int, default=0, metavar='N',
                   help='SCHED_FIFO priority 1..99 when permitted, 0 for none (default 0: the '
                   'simulator spins before each deadline, and a real-time process that spins '
                   'long can starve the kernel threads that deliver loopback packets)')
    p.add_argument('--nice', type=int, default=0, metavar='N',
                   help='nice value -20..19 when --realtime-priority is 0 (default 0); the '
                   'benchmarks use -10 so that the planning they do beside the remote does not '
                   'delay the simulated controller')
    p.add_argument('--cpus', type=_cpus, default=(), metavar='LIST',
                   help='run on these CPUs only, e.g. 1 or 0,2 (default: any); see '
                   'msg_docs/simulator.md, Timing')
    p.add_argument('--spin-us', type=_spin, default=SimulatorConfig.spin_us, metavar='US',
                   help='sleep until this long before each deadline, then poll the socket, us '
                   f'0..1000 (default {SimulatorConfig.spin_us}; 0: sleep only)')
    p.add_argument('--quality-hold-s', type=_finite, default=0.2, metavar='S',
                   help='quality must stay >= OK this long before friStart (default 0.2)')
    p.add_argument('--max-missed-in-row', type=int, default=1, metavar='N',
                   help='missed answers in a row bridged by extrapolating the last command '
                   'before command mode falls back (1..50, default 1; the functional tests '
                   'use more so that a stalled test machine does not end their goals)')
    faults = p.add_argument_group('fault injection')
    faults.add_argument('--drop-msr', type=_fraction, default=0.0, metavar='F',
                        help='lose this fraction of measurements')
    faults.add_argument('--drop-cmd', type=_fraction, default=0.0, metavar='F',
                        help='lose this fraction of commands (answers)')
    faults.add_argument('--delay-ms', type=_finite, default=0.0, metavar='D',
                        help='delay every measurement by D ms')
    faults.add_argument('--jitter-ms', type=_finite, default=0.0, metavar='J',
                        help='add uniform +-J ms to that delay')
    faults.add_argument('--duplicate', type=_fraction, default=0.0, metavar='F',
                        help='deliver this fraction of measurements twice')
    faults.add_argument('--reorder', type=_fraction, default=0.0, metavar='F',
                        help='deliver this fraction of measurements after the next one')
    faults.add_argument('--faults-from', type=_finite, default=0.0, metavar='S',
                        help='network faults start at S seconds (default 0)')
    faults.add_argument('--faults-until', type=_finite, default=None, metavar='S',
                        help='network faults end at S seconds (default: never)')
    faults.add_argument('--monitor-at', type=_finite, default=None, metavar='S',
                        help='force a fallback to monitor mode at S seconds')
    faults.add_argument('--drives-off-at', type=_finite, default=None, metavar='S',
                        help='switch the drives off at S seconds')
    faults.add_argument('--drives-on-at', type=_finite, default=None, metavar='S',
                        help='switch the drives on again at S seconds')
    faults.add_argument('--seed', type=int, default=0, metavar='N',
                        help='seed of the random faults (default 0)')
    loads = p.add_argument_group('external loads (moving the arm in the impedance strategies)')
    loads.add_argument('--push', type=_typed(parse_push), action='append', default=[],
                       metavar='JOINT=NM@T0-T1',
                       help='external torque on a joint from T0 to T1 s, e.g. A3=5.0@3-4 '
                       '(repeatable)')
    loads.add_argument('--push-wrench', type=_typed(parse_push_wrench), action='append',
                       default=[], metavar='FX,FY,FZ,TX,TY,TZ@T0-T1',
                       help='external wrench at the flange, base frame, N and Nm, from T0 to '
                       'T1 s (repeatable)')
    out = p.add_argument_group('output')
    out.add_argument('--record', default=None, metavar='PATH',
                     help='at exit, write every command and cycle to this .npz')
    out.add_argument('--summary', default=None, metavar='PATH',
                     help='at exit, write the JSON summary here')
    p.add_argument('--allow-non-loopback', action='store_true',
                   help='allow --remote/--bind outside 127.0.0.0/8')
    return p


def config_from_args(args: argparse.Namespace) -> SimulatorConfig:
    """
    Build the configuration from parsed arguments.

    :param args: the result of :func:`build_parser` ``.parse_args``
    :raises ValueError: an option is out of range
    """
    return SimulatorConfig(
        remote=args.remote, bind=args.bind, cycle_ms=args.cycle_ms, duration_s=args.duration_s,
        initial_joints_deg=(tuple(args.initial_joints_deg) if args.initial_joints_deg
                            else DEFAULT_INITIAL_JOINTS_DEG),
        quality_hold_s=args.quality_hold_s, max_missed_in_row=args.max_missed_in_row,
        faults=FaultConfig(
            drop_msr=args.drop_msr, drop_cmd=args.drop_cmd, delay_ms=args.delay_ms,
            jitter_ms=args.jitter_ms, duplicate=args.duplicate, reorder=args.reorder,
            monitor_at_s=args.monitor_at, drives_off_at_s=args.drives_off_at,
            drives_on_at_s=args.drives_on_at, faults_from_s=args.faults_from,
            faults_until_s=args.faults_until, seed=args.seed),
        record_path=args.record, summary_path=args.summary,
        allow_non_loopback=args.allow_non_loopback, spin_us=args.spin_us,
        pushes=tuple(args.push) + tuple(args.push_wrench))


def main(argv: list[str] | None = None) -> int:
    """
    Run ``lwr4_fri_sim``; return the exit code (0 ok, 1 runtime failure, 2 bad arguments).

    :param argv: arguments without the program name (default ``sys.argv[1:]``)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = config_from_args(args)
    except ValueError as err:
        parser.error(str(err))
    try:
        sim = RobotSimulator(config)
    except OSError as err:
        print(f'{_PROG}: error: cannot bind {args.bind[0]}:{args.bind[1]}: '
              f'{err.strerror or err}', file=sys.stderr)
        return 1
    host, port = sim.address
    if not 0 <= args.realtime_priority <= 99:
        parser.error(f'--realtime-priority {args.realtime_priority} is outside 0..99')
    if not -20 <= args.nice <= 19:
        parser.error(f'--nice {args.nice} is outside -20..19')
    where = pin_to_cpus(args.cpus)
    print(f'{_PROG}: KRC at {host}:{port} -> remote {config.remote[0]}:{config.remote[1]}, '
          f'cycle {config.cycle_ms} ms, {where}, '
          f'{raise_priority(args.realtime_priority, args.nice)}', file=sys.stderr, flush=True)
    for signum in _STOP_SIGNALS:
        signal.signal(signum, lambda *_: sim.request_stop())  # sets a flag, nothing more
    try:
        return _run(sim)
    finally:
        # The stop is under way: another stop signal while the process exits (a Ctrl-C
        # plus a wrapper forwarding it) must not kill it once the interpreter has put the
        # default handlers back during its shutdown.
        for signum in _STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def _run(sim: RobotSimulator) -> int:
    """Run until stopped, write the outputs, print the summary line; return the exit code."""
    # Everything allocated so far lives for the whole run: keep the collector off it.
    gc.collect()
    gc.freeze()
    try:
        summary = sim.run()
    except Exception as err:  # noqa: B902 - report any failure as one line
        print(f'{_PROG}: error: {err}', file=sys.stderr)
        sim.stop()
        return 1
    sim.stop()
    try:
        sim.write_outputs()
    except OSError as err:
        print(f'{_PROG}: error: cannot write the outputs: {err}', file=sys.stderr)
        return 1
    lat = summary['latency_us']
    print(f"{_PROG}: {summary['cycles_sent']} cycles, {summary['answered']} answered, "
          f"{summary['missed']} missed, latency median {lat['median']:.0f} us "
          f"p99 {lat['p99']:.0f} us, {summary['sessions']} command sessions",
          file=sys.stderr, flush=True)
    return 0

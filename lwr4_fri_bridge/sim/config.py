# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
Configuration of the KRC simulator: one dataclass field per command-line option.

The fault options are one nested :class:`~lwr4_fri_bridge.sim.faults.FaultConfig`
(``SimulatorConfig(faults=FaultConfig(drop_cmd=0.1))``), not copies of its fields.
:class:`SimulatorConfig` validates itself (``ValueError`` naming the option), so the CLI
and in-process users get the same checks. Addresses are loopback-only unless
``allow_non_loopback`` is set; host names other than ``localhost`` are refused without it
(resolving them could send a DNS query off the machine).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import ipaddress
import math
import socket

from lwr4_fri_bridge.robot_types import JOINT_NAMES_FRI, LWR4_LIMITS, N_JOINTS
from lwr4_fri_bridge.sim.faults import FaultConfig
from lwr4_fri_bridge.sim.loads import Push

DEFAULT_REMOTE = ('127.0.0.1', 49938)
DEFAULT_BIND = ('127.0.0.1', 0)
#: Default start pose, deg: elbow and wrist bent, far from every singularity and limit.
DEFAULT_INITIAL_JOINTS_DEG = (0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0)
MIN_CYCLE_MS = 1
MAX_CYCLE_MS = 100


def parse_host_port(text: str) -> tuple[str, int]:
    """
    Parse ``HOST:PORT`` (IPv4 literal or host name).

    :param text: e.g. ``'127.0.0.1:49938'``
    :return: (host, port)
    :raises ValueError: not of that form, or the port is outside 0..65535
    """
    host, sep, port_text = text.rpartition(':')
    if not sep or not host:
        raise ValueError(f'{text!r} is not HOST:PORT')
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f'{text!r}: port {port_text!r} is not a number') from None
    if not 0 <= port <= 65535:
        raise ValueError(f'{text!r}: port {port} is outside 0..65535')
    return host, port


def resolve_host(host: str, *, allow_non_loopback: bool) -> str:
    """
    Return the IPv4 address of ``host``, refusing non-loopback addresses unless allowed.

    :param host: an IPv4 literal, ``localhost``, or (only when allowed) a host name
    :param allow_non_loopback: accept addresses outside 127.0.0.0/8
    :raises ValueError: not loopback (and not allowed), or not resolvable
    """
    if host == 'localhost':
        return '127.0.0.1'
    try:
        address = ipaddress.IPv4Address(host)
    except ValueError:
        if not allow_non_loopback:
            raise ValueError(f'{host!r} is not an IPv4 loopback address (use 127.x.x.x, or '
                             '--allow-non-loopback for other hosts)') from None
        try:
            address = ipaddress.IPv4Address(socket.gethostbyname(host))
        except OSError as err:
            raise ValueError(f'cannot resolve {host!r}: {err}') from None
    if not address.is_loopback and not allow_non_loopback:
        raise ValueError(f'{host} is not a loopback address; pass --allow-non-loopback to '
                         'talk to another host')
    return str(address)


@dataclass(frozen=True)
class SimulatorConfig:
    """
    Every option of ``lwr4_fri_sim`` (see ``msg_docs/simulator.md``).

    :param remote: the remote's (host, port) the measurements go to
    :param bind: the KRC's own (host, port); port 0 picks a free one
    :param cycle_ms: FRI cycle, 1..100 ms (``friOpen(cycle_ms)``)
    :param duration_s: stop after this long, s (None: until stopped)
    :param initial_joints_deg: start pose, FRI order, deg
    :param quality_hold_s: how long quality must stay >= OK before friStart, s
    :param max_missed_in_row: missed answers in a row that command mode bridges by
        extrapolation before the program falls back (default 1, as strict as a KRC; more
        only for functional tests on a loaded machine)
    :param faults: the fault injection options (network and KRC faults, their window
        and seed), validated by :class:`FaultConfig` itself
    :param record_path: write the command/cycle record (.npz) here at exit
    :param summary_path: write the JSON summary here at exit
    :param record: keep the record in memory even without ``record_path``
    :param allow_non_loopback: allow addresses outside 127.0.0.0/8
    :param spin_us: busy-wait this long before each deadline, us (0: sleep only)
    :param pushes: external loads on a schedule (``--push``, ``--push-wrench``)
    """

    remote: tuple[str, int] = DEFAULT_REMOTE
    bind: tuple[str, int] = DEFAULT_BIND
    cycle_ms: int = 1
    duration_s: float | None = None
    initial_joints_deg: tuple[float, ...] = DEFAULT_INITIAL_JOINTS_DEG
    quality_hold_s: float = 0.2
    max_missed_in_row: int = 1
    faults: FaultConfig = field(default_factory=FaultConfig)
    record_path: str | None = None
    summary_path: str | None = None
    record: bool = False
    allow_non_loopback: bool = False
    spin_us: int = 50
    pushes: tuple[Push, ...] = ()

    def __post_init__(self) -> None:
        """Check every option; raise ValueError naming the first bad one."""
        if isinstance(self.cycle_ms, bool) or not isinstance(self.cycle_ms, int) \
                or not MIN_CYCLE_MS <= self.cycle_ms <= MAX_CYCLE_MS:
            raise ValueError(f'--cycle-ms {self.cycle_ms!r} must be an integer in '
                             f'{MIN_CYCLE_MS}..{MAX_CYCLE_MS}')
        for name, (host, port) in (('--remote', self.remote), ('--bind', self.bind)):
            if not 0 <= port <= 65535 or (name == '--remote' and port == 0):
                raise ValueError(f'{name} port {port} is outside '
                                 f'{1 if name == "--remote" else 0}..65535')
            try:
                resolve_host(host, allow_non_loopback=self.allow_non_loopback)
            except ValueError as err:
                raise ValueError(f'{name}: {err}') from None
        if self.duration_s is not None and not (math.isfinite(self.duration_s)
                                                and self.duration_s > 0.0):
            raise ValueError(f'--duration-s {self.duration_s} must be a positive time')
        if not (math.isfinite(self.quality_hold_s) and self.quality_hold_s >= 0.0):
            raise ValueError(f'--quality-hold-s {self.quality_hold_s} must be >= 0')
        if isinstance(self.max_missed_in_row, bool) or not isinstance(
                self.max_missed_in_row, int) or not 1 <= self.max_missed_in_row <= 50:
            raise ValueError(f'--max-missed-in-row {self.max_missed_in_row!r} must be an '
                             'integer in 1..50')
        if not 0 <= self.spin_us <= 1000:
            raise ValueError(f'spin_us {self.spin_us} is outside 0..1000')
        if not all(isinstance(p, Push) for p in self.pushes):
            raise ValueError(f'pushes must be Push values, got {self.pushes!r}')
        if not isinstance(self.faults, FaultConfig):
            raise ValueError(f'faults must be a FaultConfig, got {self.faults!r}')
        self._check_joints()

    def _check_joints(self) -> None:
        q = self.initial_joints_deg
        if len(q) != N_JOINTS or not all(math.isfinite(v) for v in q):
            raise ValueError(f'--initial-joints-deg needs {N_JOINTS} finite values, got {q!r}')
        for name, v, lo, hi in zip(JOINT_NAMES_FRI, q, LWR4_LIMITS.lower, LWR4_LIMITS.upper):
            if not lo - 1e-12 <= math.radians(v) <= hi + 1e-12:
                raise ValueError(f'--initial-joints-deg: {name} = {v} deg is outside '
                                 f'[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}] deg')

    @property
    def cycle_s(self) -> float:
        """Return the cycle time, s."""
        return self.cycle_ms * 1e-3

    @property
    def initial_joints_rad(self) -> tuple[float, ...]:
        """Return the start pose, rad, clamped onto the limits."""
        return tuple(min(max(math.radians(v), lo), hi) for v, lo, hi in
                     zip(self.initial_joints_deg, LWR4_LIMITS.lower, LWR4_LIMITS.upper))

    def remote_address(self) -> tuple[str, int]:
        """Return the remote's (IPv4 address, port)."""
        return (resolve_host(self.remote[0], allow_non_loopback=self.allow_non_loopback),
                self.remote[1])

    def bind_address(self) -> tuple[str, int]:
        """Return the KRC's own (IPv4 address, port)."""
        return (resolve_host(self.bind[0], allow_non_loopback=self.allow_non_loopback),
                self.bind[1])

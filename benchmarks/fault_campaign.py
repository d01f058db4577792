# Copyright 2026 The lwr4_fri_bridge authors
# SPDX-License-Identifier: Apache-2.0
"""
The whole fault campaign: the suite's rows and the long ones, each checked the same way.

Runs every row of ``test/test_fault_campaign.py`` and the rows too long or too harsh for the
suite (command loss, 30 % loss as the issue tried, long jitter), with the checks of
``check_row`` (true reason, the fault seen, recovery on the same loop process, no limit
broken in the simulator's record), and prints one line per row.

Usage: ``python benchmarks/fault_campaign.py [--rows NAME,...] [--repeat N]``; exits 1 if a
row failed its checks.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))

from test_fault_campaign import (_window, check_row, MISSED, Row, ROWS,  # noqa: E402
                                 run_row, SUCCEEDED)

QUALITY = (MISSED[0], 'fell back to monitor mode (quality)')
LONG_ROWS = (
    Row('command loss 5%', _window(2.5, '--drop-cmd', '0.05', '--seed', '2'),
        (SUCCEEDED, MISSED), quiet_after_s=2.5, evidence='commands_dropped'),
    Row('measurement loss 30%', _window(3.0, '--drop-msr', '0.3', '--seed', '7'),
        (SUCCEEDED, MISSED, QUALITY), quiet_after_s=3.0, evidence='measurements_dropped'),
    Row('command loss 30%', _window(3.0, '--drop-cmd', '0.3', '--seed', '8'),
        (SUCCEEDED, MISSED, QUALITY), quiet_after_s=3.0, evidence='commands_dropped'),
    Row('everything at once', _window(4.0, '--drop-msr', '0.02', '--drop-cmd', '0.02',
                                      '--delay-ms', '2', '--jitter-ms', '2', '--duplicate',
                                      '0.05', '--reorder', '0.02', '--seed', '9'),
        (SUCCEEDED, MISSED, QUALITY), quiet_after_s=4.0, evidence='measurements_dropped',
        degrees=60.0),
)


def main() -> None:
    """Run the chosen rows and print what each did."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    every = ROWS + LONG_ROWS
    parser.add_argument('--rows', default='', help='comma-separated row names (default all)')
    parser.add_argument('--repeat', type=int, default=1, help='run each row this often')
    args = parser.parse_args()
    chosen = [r for r in every if not args.rows or r.name in args.rows.split(',')]
    failed = 0
    for row in chosen:
        for k in range(args.repeat):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.monotonic()
                result = run_row(Path(tmp), row)
                try:
                    check_row(row, result)
                    verdict = 'ok'
                except AssertionError as err:
                    failed += 1
                    verdict = 'FAILED: ' + ' '.join(str(err).split())[:300]
            print(f'{row.name:34s} #{k + 1} {time.monotonic() - t0:5.1f} s  first: '
                  f'{result.first[0].name} {result.first[1]!r}; then: '
                  f'{[r[0].name for r in result.recovery]}; {verdict}', flush=True)
    print(f'{len(chosen) * args.repeat - failed} of {len(chosen) * args.repeat} row runs passed')
    sys.exit(1 if failed else 0)


if __name__ == '__main__':
    main()

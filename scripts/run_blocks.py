#!/usr/bin/env python3
"""Block means of training runs' metrics.csv, as docs/runs/README.md defines them.

Usage: scripts/run_blocks.py [--block ENV_STEPS] RUN_DIR_OR_METRICS_CSV ...

Per block of env steps (default 0.5 M): the stochastic lifted rate and the support-contact share
of episode ends (means of the rows' rates weighted by their `episodes`; rows without episodes are
skipped), the median value loss and the median env steps/s. Standard library only.
"""
import argparse
import csv
import math
import os
import signal
import statistics
import sys


def rows_of(path):
    if os.path.isdir(path):
        path = os.path.join(path, "metrics.csv")
    with open(path, newline="") as f:
        return path, list(csv.DictReader(f))


def number(row, key):
    try:
        value = float(row.get(key, "nan"))
    except ValueError:
        return math.nan
    return value


def weighted(rows, key):
    pairs = [(number(r, key), number(r, "episodes")) for r in rows]
    pairs = [(v, n) for v, n in pairs if math.isfinite(v) and math.isfinite(n) and n > 0]
    total = sum(n for _, n in pairs)
    return sum(v * n for v, n in pairs) / total if total else math.nan


def median(rows, key):
    values = [number(r, key) for r in rows]
    values = [v for v in values if math.isfinite(v)]
    return statistics.median(values) if values else math.nan


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--block", type=float, default=5e5, help="env steps per block")
    parser.add_argument("runs", nargs="+")
    args = parser.parse_args()
    if args.block <= 0:
        sys.exit("run_blocks: --block must be positive")
    for run in args.runs:
        path, rows = rows_of(run)
        print(f"{path}  (block {args.block / 1e6:g} M env steps)")
        print(f"{'from M':>7} {'lifted %':>9} {'support %':>10} {'value loss':>11} {'env steps/s':>12}")
        blocks = {}
        for r in rows:
            steps = number(r, "env_steps")
            if math.isfinite(steps):
                blocks.setdefault(int(steps // args.block), []).append(r)
        for b in sorted(blocks):
            rs = blocks[b]
            print(
                f"{b * args.block / 1e6:7.2f} {100 * weighted(rs, 'lifted_rate'):9.1f} "
                f"{100 * weighted(rs, 'end_support_contact'):10.1f} {median(rs, 'value_loss'):11.3f} "
                f"{median(rs, 'steps_per_second'):12.0f}"
            )


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Block means of training runs' metrics.csv, as docs/runs/README.md defines them.

Usage: scripts/run_blocks.py [--block ENV_STEPS | --wall SECONDS] RUN_DIR_OR_METRICS_CSV ...

Per block of env steps (default 0.5 M) or of cumulative wall seconds (`--wall 600`: per 10 min):
the stochastic lifted rate and the support-contact share of episode ends, the median value loss
and the median env steps/s. A row's rates are means over the last 200 episodes; each row is
weighted by the episodes that finished since the row before it (`episodes` counts from the
learner's start, so a drop marks a resume and the row's own count is taken as new), and rows
without new episodes or without a rate are skipped. Standard library only.
"""
import argparse
import math
import signal
import statistics

from block_table import STEPS, WALL, add_block_scale, block_scale, read_rows


def number(row, key):
    try:
        value = float(row.get(key, "nan"))
    except ValueError:
        return math.nan
    return value


def with_new_episodes(rows):
    """Each row paired with the episodes finished since the previous row."""
    previous = 0.0
    out = []
    for r in rows:
        total = number(r, "episodes")
        if not math.isfinite(total):
            out.append((r, math.nan))
            continue
        out.append((r, total - previous if total >= previous else total))
        previous = total
    return out


def weighted(rows, key):
    pairs = [(number(r, key), n) for r, n in rows]
    pairs = [(v, n) for v, n in pairs if math.isfinite(v) and math.isfinite(n) and n > 0]
    total = sum(n for _, n in pairs)
    return sum(v * n for v, n in pairs) / total if total else math.nan


def median(rows, key):
    values = [number(r, key) for r, _ in rows]
    values = [v for v in values if math.isfinite(v)]
    return statistics.median(values) if values else math.nan


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_block_scale(parser, default=(STEPS, 5e5))
    parser.add_argument("runs", nargs="+")
    args = parser.parse_args()
    key, width = block_scale(args, "run_blocks")
    columns = f"{'lifted %':>9} {'support %':>10} {'value loss':>11} {'env steps/s':>12}"
    if key == WALL:
        title, header = f"block {width:g} s of wall time", f"{'from min':>8} {'to M':>6} {columns}"
        label = lambda b, rs: f"{b * width / 60:8.0f} {number(rs[-1][0], 'env_steps') / 1e6:6.2f}"
    else:
        title, header = f"block {width / 1e6:g} M env steps", f"{'from M':>7} {columns}"
        label = lambda b, rs: f"{b * width / 1e6:7.2f}"
    for run in args.runs:
        path, rows = read_rows(run, "metrics.csv", "run_blocks")
        print(f"{path}  ({title})")
        print(header)
        blocks = {}
        for r, n in with_new_episodes(rows):
            at = number(r, key)
            if math.isfinite(at):
                blocks.setdefault(int(at // width), []).append((r, n))
        for b in sorted(blocks):
            rs = blocks[b]
            print(
                f"{label(b, rs)} {100 * weighted(rs, 'lifted_rate'):9.1f} "
                f"{100 * weighted(rs, 'end_support_contact'):10.1f} {median(rs, 'value_loss'):11.3f} "
                f"{median(rs, 'steps_per_second'):12.0f}"
            )

if __name__ == "__main__":
    main()

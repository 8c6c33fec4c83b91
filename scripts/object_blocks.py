#!/usr/bin/env python3
"""Per-object lifted rates of a training run over time, from its objects.csv (docs/metrics.md).

Usage: scripts/object_blocks.py [--wall SECONDS | --block ENV_STEPS] [--goal] RUN_DIR_OR_OBJECTS_CSV

One row per target object, one column per block of cumulative wall time (default 30 min) or of
env steps: the stochastic lifted rate in % (goal rate with --goal) of the object's episodes whose
checkpoint block ended in that block ('.' where it had none). Objects are sorted by their rate in
the last block. The last rows give the mean over objects (each object counted once, as the
evaluation's per-object table) and how many objects were lifted in at least half of their
episodes. Standard library only.
"""
import argparse
import math
import signal
import sys

from block_table import STEPS, WALL, add_block_scale, block_scale, read_rows


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_block_scale(parser, default=(WALL, 1800.0))
    parser.add_argument("--goal", action="store_true", help="goal rate instead of lifted rate")
    parser.add_argument("run")
    args = parser.parse_args()
    key, width = block_scale(args, "object_blocks")
    by_steps = key == STEPS
    rate = "goal_rate" if args.goal else "lifted_rate"

    # (object, block) -> [episodes, successes]
    cells = {}
    _, rows = read_rows(args.run, "objects.csv", "object_blocks")
    for n, r in enumerate(rows, start=2):
        try:
            position, episodes, value = float(r[key]), int(r["episodes"]), float(r[rate])
            obj = r["object"]
        except (KeyError, TypeError, ValueError):
            sys.exit(f"object_blocks: line {n} of objects.csv is not a row of its format: {r}")
        if not (math.isfinite(position) and math.isfinite(value)) or episodes <= 0:
            continue
        cell = cells.setdefault((obj, int(position // width)), [0, 0.0])
        cell[0] += episodes
        cell[1] += value * episodes
    if not cells:
        sys.exit("object_blocks: no rows with episodes")
    blocks = sorted({b for _, b in cells})
    objects = sorted({o for o, _ in cells})

    def pct(obj, b):
        c = cells.get((obj, b))
        return 100.0 * c[1] / c[0] if c else math.nan

    last = blocks[-1]
    objects.sort(key=lambda o: (-(pct(o, last) if math.isfinite(pct(o, last)) else -1.0), o))
    label = (lambda b: f"{b * width / 60:5.0f}'") if not by_steps else (lambda b: f"{b * width / 1e6:5.1f}M")
    name_width = max(len("mean over objects"), *(len(o) for o in objects))
    print(f"{rate} % per block of {width:g} {'s of wall time' if not by_steps else 'env steps'} (block start)")
    print(f"{'object':<{name_width}} " + " ".join(label(b) for b in blocks))
    for o in objects:
        print(f"{o:<{name_width}} " + " ".join("     ." if not math.isfinite(v) else f"{v:6.0f}" for v in (pct(o, b) for b in blocks)))
    means, halves = [], []
    for b in blocks:
        values = [pct(o, b) for o in objects if math.isfinite(pct(o, b))]
        means.append(sum(values) / len(values) if values else math.nan)
        halves.append(sum(1 for v in values if v >= 50.0))
    print(f"{'mean over objects':<{name_width}} " + " ".join(f"{m:6.1f}" for m in means))
    print(f"{'objects >= 50 %':<{name_width}} " + " ".join(f"{h:6d}" for h in halves))


if __name__ == "__main__":
    main()

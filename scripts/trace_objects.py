#!/usr/bin/env python3
"""How a policy approaches each object, from a `promptpick eval --trace FILE.csv` (docs/metrics.md).

Usage: scripts/trace_objects.py TRACE.csv [TRACE.csv ...]

One row per target object, means over its traced episodes: the target centre's height at the
first step (half the height of an object resting on its support), the lowest the hand's grasp
point came above the support, the closest the fingertips came to the target's centre (the grab
term's distance), the most the five servos closed (0 open, 1 closed), the share lifted, and how
the episodes ended. A policy that hovers over flat objects shows a lowest grasp height well
above twice the target's centre height and the hand closing in the air; one that drives into the
table ends in support_contact with a grasp height near or below 0. Standard library only.
"""
import collections
import csv
import signal
import statistics
import sys

NEEDED = ("seed", "env", "episode", "object", "grasp_h", "target_h", "tip_distance", "lifted", "end")
SERVOS = ("servo_thumb_opp", "servo_thumb_flex", "servo_index", "servo_middle", "servo_ring")


def episodes_of(path):
    """(object, [rows]) per traced episode, in file order."""
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in NEEDED + SERVOS if c not in (reader.fieldnames or [])]
            if missing:
                sys.exit(f"trace_objects: {path} is not an eval trace: no column {', '.join(missing)}")
            episodes = collections.OrderedDict()
            for line, row in enumerate(reader, start=2):
                episodes.setdefault((row["seed"], row["env"], row["episode"]), []).append((line, row))
    except OSError as e:
        sys.exit(f"trace_objects: cannot read {path}: {e}")
    return [(rows[0][1]["object"], rows) for rows in episodes.values()]


def number(path, line, row, column):
    try:
        return float(row[column])
    except (TypeError, ValueError):
        sys.exit(f"trace_objects: {path} line {line}: {column} is not a number: {row[column]!r}")


def summary(path, rows):
    values = lambda c: [number(path, line, row, c) for line, row in rows]
    return {
        "target_h": values("target_h")[0],
        "grasp_h": min(values("grasp_h")),
        "tip": min(values("tip_distance")),
        "closed": max(max(values(s)) for s in SERVOS),
        "lifted": max(values("lifted")),
        "end": rows[-1][1]["end"] or "none",
    }


def main():
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        sys.exit(__doc__)
    for path in sys.argv[1:]:
        per_object = collections.defaultdict(list)
        for name, rows in episodes_of(path):
            per_object[name].append(summary(path, rows))
        print(path)
        print(f"{'object':26s} {'eps':>4s} {'target_h':>8s} {'grasp_h':>8s} {'tip':>6s} {'closed':>6s} {'lifted':>6s}  ends")
        for name, eps in sorted(per_object.items()):
            mean = lambda k: statistics.mean(e[k] for e in eps)
            ends = collections.Counter(e["end"] for e in eps)
            ends_text = " ".join(f"{k}={v}" for k, v in sorted(ends.items()))
            print(
                f"{name:26s} {len(eps):4d} {mean('target_h'):8.3f} {mean('grasp_h'):8.3f} {mean('tip'):6.3f}"
                f" {mean('closed'):6.2f} {mean('lifted'):6.2f}  {ends_text}"
            )


if __name__ == "__main__":
    main()

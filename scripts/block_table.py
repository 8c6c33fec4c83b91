"""What scripts/run_blocks.py and scripts/object_blocks.py share: the block-width flags and
reading a run's CSV file. Standard library only."""
import csv
import os
import sys

WALL, STEPS = "wall_seconds", "env_steps"


def add_block_scale(parser, default):
    """`--wall SECONDS` or `--block ENV_STEPS` (one at a time); `default` is (WALL or STEPS, width)
    for when neither is given, and shows in the help."""
    kind, width = default
    scale = parser.add_mutually_exclusive_group()
    scale.add_argument("--wall", type=float, help="wall seconds per block" + (f" (default {width:g})" if kind == WALL else ""))
    scale.add_argument("--block", type=float, help="env steps per block" + (f" (default {width:g})" if kind == STEPS else ""))
    parser.set_defaults(block_scale_default=default)


def block_scale(args, prog):
    """(CSV column, block width) the flags of `add_block_scale` chose; exits on a width that is not
    positive."""
    if args.wall is not None:
        key, width = WALL, args.wall
    elif args.block is not None:
        key, width = STEPS, args.block
    else:
        key, width = args.block_scale_default
    if not width > 0:
        sys.exit(f"{prog}: the block width must be positive")
    return key, width


def read_rows(path, file_name, prog):
    """(path read, rows as dicts) of RUN_DIR/file_name or of the CSV file given; exits naming the
    file and the reason when it cannot be read."""
    if os.path.isdir(path):
        path = os.path.join(path, file_name)
    try:
        with open(path, newline="") as f:
            return path, list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        sys.exit(f"{prog}: cannot read {path}: {e}")

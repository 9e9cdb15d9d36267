"""Carry part-way sessions between machines or sittings as small committed files.

    python results/carry_checkpoints.py pack RUNS DEST     # before a sitting ends
    python results/carry_checkpoints.py unpack DEST RUNS   # on the next machine, then rerun

pack: every session under RUNS with a checkpoint (sessions/session_NNNN.ckpt, several hundred MB
for car racing) is written under DEST at the same relative path as session_NNNN.ckpt.xz (each
replay-buffer frame once, LZMA; tens of MB), with the run's config.yaml and resume log; packed
checkpoints of sessions that have since finished under RUNS are removed.
unpack: the reverse, never over a local checkpoint that is as far on or a finished session.
Rerunning the study's command then resumes from the unpacked checkpoints, bit for bit.
Checkpoints are read without running any code they may carry, and symlinks are skipped; a
checkpoint that is torn or would run code stops the carrying with one line and exit status 2.
"""

import argparse
import sys
from pathlib import Path

from ctrl_bench.run import checkpoints


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("pack", "unpack"))
    ap.add_argument("src", type=Path)
    ap.add_argument("dest", type=Path)
    args = ap.parse_args()
    if not args.src.is_dir():
        ap.error(f"{args.src} is not a folder")
    move = checkpoints.pack_runs if args.action == "pack" else checkpoints.unpack_runs
    try:
        written = move(args.src, args.dest)
    except (checkpoints.CheckpointError, OSError) as e:  # OSError: e.g. the disk is full
        print(f"carry_checkpoints: error: {e}", file=sys.stderr)
        sys.exit(2)
    for path in written:
        print(f"{path}  {path.stat().st_size / 2**20:.1f} MB")
    if not written:
        print(f"nothing to {args.action}")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Write a world's camera colour, depth and top-down pictures (what ``fetchd sim snapshot`` does).

    .venv/bin/python scripts/sim_snapshot.py --world home-1 --out /tmp/home-1
    .venv/bin/python scripts/sim_snapshot.py --world random --seed 7 --out /tmp/seed-7
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fetchd.sim_driver.snapshot import write_snapshot  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default="home-1", choices=("home-1", "random"))
    ap.add_argument("--seed", type=int, default=1, help="seed of a random world")
    ap.add_argument("--out", required=True, help="directory to write into (created if missing)")
    args = ap.parse_args(argv)
    for kind, path in write_snapshot(args.world, args.seed, args.out).items():
        print(f"{kind:10s} {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

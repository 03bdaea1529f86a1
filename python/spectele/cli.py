"""The ``spectele`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import demo
from .errors import SpecteleError


def _demo(args: argparse.Namespace) -> int:
    result = demo.run(
        seed=args.seed,
        points=args.points,
        noise=args.noise,
        bandwidth=args.bandwidth,
        voxel_size=args.voxel_size,
    )
    print(demo.report(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spectele", description="Haptic-guided assisted telemanipulation."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    d = commands.add_parser(
        "demo",
        help="recover a known pose of a procedurally made object by spectral correlation",
    )
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.add_argument("--points", type=int, default=20000, help="points per cloud (default 20000)")
    d.add_argument("--noise", type=float, default=0.0005, help="scene noise, metres (0.0005)")
    d.add_argument("--bandwidth", type=int, default=64, help="SO(3) bandwidth, power of two (64)")
    d.add_argument("--voxel-size", type=float, default=0.003, help="voxel edge, metres (0.003)")
    d.set_defaults(handler=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.handler(args)
    except SpecteleError as error:
        print(f"spectele: error: {error}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())

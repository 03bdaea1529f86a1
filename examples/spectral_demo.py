"""Recover a known pose of a procedurally made object by spectral correlation.

Run: python examples/spectral_demo.py [seed]
"""

from __future__ import annotations

import sys

from spectele import demo


def main(seed: int = 0) -> None:
    result = demo.run(seed=seed)
    print(demo.report(result))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 0)

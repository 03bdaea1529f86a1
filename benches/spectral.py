"""End-to-end timings of spectele's spectral core against plain NumPy.

What it measures, each case run in one process with spectele and a NumPy
implementation of the same computation interleaved (machines are shared and
noisy; medians are reported, with the min and max of the repeats):

1. ``so3_correlation`` at B = 16, 32, 64 on the coefficients of two Extended
   Gaussian Images. The NumPy baseline is the same fast algorithm (Wigner-d
   transform over beta, then an unnormalised inverse 2-D FFT over (m, m')) with
   the d tables precomputed outside the timed region. The first spectele call,
   which builds and caches the Wigner table, is reported separately.
2. ``phase_correlation`` of two 128^3 occupancy grids, and
   ``PhaseCorrelator.correlate`` (scene spectrum reused), against
   ``rfftn`` / normalised cross-power spectrum / ``irfftn`` / ``argmax``.
3. ``sh_coefficients`` at B = 64 against ``rfft`` over phi and a weighted
   sum with ``d^l_{m0}``.

Before timing, every case checks that both implementations agree (SO(3):
to 1e-9 of max|C|; SH: to 1e-9 of max|f_lm|; translation: the same integer
peak index). Targets that are missed print MISS; the exit code stays 0.

Run::

    python benches/spectral.py              # 15 repeats per case
    python benches/spectral.py --repeats 31
    python benches/spectral.py --quick      # smoke run: 3 repeats
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import spectele
from numpy.typing import NDArray
from spectele.spectral import (
    PhaseCorrelator,
    egi,
    phase_correlation,
    quadrature_weights,
    sh_coefficients,
    so3_correlation,
    voxelize,
    wigner_d_grid,
)

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

SO3_BANDWIDTHS = (16, 32, 64)
SO3_TARGETS_MS = {32: 5.0, 64: 40.0}
SOFT_REFERENCE = (
    "reference: SOFT (Fortran+FFTW) ~85 ms at B=64, ~7 ms at B=32 on this machine class"
)
GRID_SIDE = 128
PHASE_TARGET_MS = 60.0
SH_BANDWIDTH = 64
QUICK_REPEATS = 3


# --------------------------------------------------------------------------- timing


@dataclass(frozen=True)
class Timing:
    """Seconds of each repeat of one implementation."""

    samples: list[float]

    @property
    def median_ms(self) -> float:
        return 1e3 * statistics.median(self.samples)

    @property
    def min_ms(self) -> float:
        return 1e3 * min(self.samples)

    @property
    def max_ms(self) -> float:
        return 1e3 * max(self.samples)


def interleaved(
    spectele_run: Callable[[], object], numpy_run: Callable[[], object], repeats: int
) -> tuple[Timing, Timing]:
    """Times both callables ``repeats`` times each, alternating which goes first,
    after one untimed warm-up call of each."""
    spectele_run()
    numpy_run()
    runs = {"spectele": spectele_run, "numpy": numpy_run}
    samples: dict[str, list[float]] = {"spectele": [], "numpy": []}
    for i in range(repeats):
        order = ("spectele", "numpy") if i % 2 == 0 else ("numpy", "spectele")
        for name in order:
            start = time.perf_counter()
            runs[name]()
            samples[name].append(time.perf_counter() - start)
    return Timing(samples["spectele"]), Timing(samples["numpy"])


def check(condition: bool, message: str) -> None:
    """An assertion that ``python -O`` does not strip."""
    if not condition:
        raise AssertionError(message)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Row:
    case: str
    spectele: Timing
    numpy: Timing | None
    target_ms: float | None

    @property
    def status(self) -> str:
        if self.target_ms is None:
            return "-"
        return "PASS" if self.spectele.median_ms <= self.target_ms else "MISS"


def format_ms(value: float) -> str:
    if value >= 100:
        return f"{value:.0f}"
    if value >= 10:
        return f"{value:.1f}"
    if value >= 1:
        return f"{value:.2f}"
    return f"{value:.3f}"


def spread(t: Timing) -> str:
    if len(t.samples) == 1:
        return "(single)"
    return f"{format_ms(t.min_ms)}-{format_ms(t.max_ms)}"


def print_table(rows: list[Row], repeats: int) -> None:
    header = (
        f"{'case':<34} {'spectele ms':>11} {'(min-max)':>15} {'numpy ms':>10} "
        f"{'(min-max)':>15} {'np/spt':>7} {'target':>9} {'status':>6}"
    )
    print()
    print(f"median of {repeats} interleaved repeats (ms); np/spt = numpy median / spectele median")
    print(header)
    print("-" * len(header))
    for row in rows:
        np_median = format_ms(row.numpy.median_ms) if row.numpy else "-"
        np_spread = spread(row.numpy) if row.numpy else "-"
        ratio = f"{row.numpy.median_ms / row.spectele.median_ms:.1f}x" if row.numpy else "-"
        target = f"<= {row.target_ms:g}" if row.target_ms is not None else "-"
        print(
            f"{row.case:<34} {format_ms(row.spectele.median_ms):>11} {spread(row.spectele):>15} "
            f"{np_median:>10} {np_spread:>15} {ratio:>7} {target:>9} {row.status:>6}"
        )


def print_summary(rows: list[Row]) -> None:
    print()
    print("summary:")
    for row in rows:
        if row.target_ms is None:
            continue
        print(
            f"{row.case}: median {format_ms(row.spectele.median_ms)} ms "
            f"(target <= {row.target_ms:g} ms) {row.status}"
        )


# --------------------------------------------------------------------------- inputs


def random_rotation(rng: np.random.Generator) -> FloatArray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    rotation: FloatArray = q
    return rotation


def clustered_normals(rng: np.random.Generator, count: int = 20_000) -> FloatArray:
    """Unit normals gathered around a few random directions, like a scan's surfaces."""
    centres = rng.standard_normal((6, 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    which = rng.integers(0, len(centres), size=count)
    normals = centres[which] + 0.25 * rng.standard_normal((count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals


def random_real_coefficients(bandwidth: int, rng: np.random.Generator) -> ComplexArray:
    """Coefficients of a real function (``f_l^-m = (-1)^m conj(f_l^m)``)."""
    c = np.zeros(bandwidth * bandwidth, dtype=np.complex128)
    for l in range(bandwidth):  # noqa: E741 (l is the degree)
        c[l * (l + 1)] = rng.standard_normal()
        for m in range(1, l + 1):
            value = complex(rng.standard_normal(), rng.standard_normal())
            c[l * (l + 1) + m] = value
            c[l * (l + 1) - m] = value.conjugate() * (-1) ** m
    return c


# --------------------------------------------------------------------------- SO(3)


def numpy_so3_correlation(
    f_lm: ComplexArray, g_lm: ComplexArray, d_tables: list[FloatArray]
) -> FloatArray:
    """``C[alpha, beta, gamma]`` by the fast algorithm in NumPy; ``d_tables[l]`` is
    ``wigner_d_grid(l, B)`` (``[j, m + l, m' + l]``)."""
    bandwidth = len(d_tables)
    n = 2 * bandwidth
    width = 2 * bandwidth - 1
    # S[j, m + B - 1, m' + B - 1] = sum_l f_l^m conj(g_l^m') d^l_{m m'}(beta_j).
    s = np.zeros((n, width, width), dtype=np.complex128)
    for l, d in enumerate(d_tables):  # noqa: E741 (l is the degree)
        lo, hi = bandwidth - 1 - l, bandwidth + l
        block = l * l, (l + 1) * (l + 1)  # f_l^m for m = -l..l
        product = np.outer(f_lm[block[0] : block[1]], np.conj(g_lm[block[0] : block[1]]))
        s[:, lo:hi, lo:hi] += d * product
    # Orders to FFT bins m mod 2B (bin B, the Nyquist order, stays zero).
    b = bandwidth
    spectrum = np.zeros((n, n, n), dtype=np.complex128)
    spectrum[:, :b, :b] = s[:, b - 1 :, b - 1 :]
    spectrum[:, :b, b + 1 :] = s[:, b - 1 :, : b - 1]
    spectrum[:, b + 1 :, :b] = s[:, : b - 1, b - 1 :]
    spectrum[:, b + 1 :, b + 1 :] = s[:, : b - 1, : b - 1]
    # sum_{m, m'} S e^{+i m alpha_a} e^{+i m' gamma_c}: unnormalised inverse FFT.
    c = np.fft.ifft2(spectrum, axes=(1, 2), norm="forward")  # [beta, alpha, gamma]
    result: FloatArray = np.ascontiguousarray(c.real.transpose(1, 0, 2))
    return result


def so3_case(bandwidth: int, repeats: int, rng: np.random.Generator) -> list[Row]:
    # The Wigner table of B is built by whichever call first needs it, and
    # sh_coefficients does; so the cold call runs on synthetic coefficients first.
    cold_f = random_real_coefficients(bandwidth, rng)
    cold_g = random_real_coefficients(bandwidth, rng)
    start = time.perf_counter()
    so3_correlation(cold_f, cold_g)
    first_call = time.perf_counter() - start

    normals = clustered_normals(rng)
    f_lm = sh_coefficients(egi(normals @ random_rotation(rng).T, bandwidth))
    g_lm = sh_coefficients(egi(normals, bandwidth))
    d_tables = [wigner_d_grid(degree, bandwidth) for degree in range(bandwidth)]

    expected = so3_correlation(f_lm, g_lm)
    got = numpy_so3_correlation(f_lm, g_lm, d_tables)
    scale = float(np.max(np.abs(expected)))
    error = float(np.max(np.abs(got - expected)))
    check(got.shape == expected.shape, f"B={bandwidth}: shape {got.shape} != {expected.shape}")
    check(error <= 1e-9 * scale, f"B={bandwidth}: numpy baseline off by {error:.3g} of {scale:.3g}")

    spt, npy = interleaved(
        lambda: so3_correlation(f_lm, g_lm),
        lambda: numpy_so3_correlation(f_lm, g_lm, d_tables),
        repeats,
    )
    first = Timing([first_call])
    return [
        Row(f"so3_correlation B={bandwidth} first call", first, None, None),
        Row(f"so3_correlation B={bandwidth}", spt, npy, SO3_TARGETS_MS.get(bandwidth)),
    ]


# --------------------------------------------------------------------------- R^3


def numpy_phase_peak(f_hat: ComplexArray, g: FloatArray) -> tuple[int, int, int]:
    """Integer peak of the phase correlation of a grid with spectrum ``f_hat`` and ``g``."""
    r = f_hat * np.conj(np.fft.rfftn(g))
    r /= np.maximum(np.abs(r), np.finfo(np.float64).tiny)
    delta = np.fft.irfftn(r, s=g.shape, axes=(0, 1, 2))
    i, j, k = np.unravel_index(int(np.argmax(delta)), delta.shape)
    return int(i), int(j), int(k)


def numpy_phase_correlation(f: FloatArray, g: FloatArray) -> tuple[int, int, int]:
    return numpy_phase_peak(np.fft.rfftn(f), g)


def blob_grids(rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
    """Occupancy of a random blob and of the same blob shifted by a few voxels."""
    resolution = 0.05
    side = GRID_SIDE * resolution
    points = side / 2 + rng.standard_normal((60_000, 3)) * np.array([0.9, 0.6, 0.4])
    shift = np.array([3.0, -5.0, 2.0]) * resolution
    origin = np.zeros(3)
    shape = (GRID_SIDE, GRID_SIDE, GRID_SIDE)
    model = voxelize(points, resolution, origin=origin, shape=shape)
    scene = voxelize(points + shift, resolution, origin=origin, shape=shape)
    return scene.values, model.values


def phase_case(repeats: int, rng: np.random.Generator) -> list[Row]:
    f, g = blob_grids(rng)
    expected = tuple(int(x) for x in phase_correlation(f, g).index)
    got = numpy_phase_correlation(f, g)
    check(got == expected, f"phase correlation peaks differ: numpy {got}, spectele {expected}")
    correlator = PhaseCorrelator(f)
    check(
        tuple(int(x) for x in correlator.correlate(g).index) == expected,
        "PhaseCorrelator peak differs from phase_correlation",
    )
    f_hat = np.fft.rfftn(f)

    full = interleaved(
        lambda: phase_correlation(f, g), lambda: numpy_phase_correlation(f, g), repeats
    )
    reused = interleaved(
        lambda: correlator.correlate(g), lambda: numpy_phase_peak(f_hat, g), repeats
    )
    n = GRID_SIDE
    return [
        Row(f"phase_correlation {n}^3", *full, PHASE_TARGET_MS),
        Row(f"PhaseCorrelator.correlate {n}^3", *reused, None),
    ]


# --------------------------------------------------------------------------- S^2


@dataclass(frozen=True)
class ShTables:
    """What the NumPy harmonic transform precomputes once per bandwidth."""

    d0: FloatArray
    """``[m, l, j]``: ``sqrt((2l+1)/4pi) d^l_{m0}(theta_j)``, zero for ``l < m``."""
    scale: FloatArray
    """``[j]``: ``w_j 2 pi / 2B``."""
    positive: NDArray[np.intp]
    negative: NDArray[np.intp]
    valid: NDArray[np.bool_]
    sign: FloatArray


def sh_tables(bandwidth: int) -> ShTables:
    n = 2 * bandwidth
    d0 = np.zeros((bandwidth, bandwidth, n))
    for l in range(bandwidth):  # noqa: E741 (l is the degree)
        d = wigner_d_grid(l, bandwidth)
        norm = np.sqrt((2 * l + 1) / (4 * np.pi))
        d0[: l + 1, l, :] = norm * d[:, l : 2 * l + 1, l].T
    order, degree = np.meshgrid(np.arange(bandwidth), np.arange(bandwidth), indexing="ij")
    valid = degree >= order
    return ShTables(
        d0=d0,
        scale=quadrature_weights(bandwidth) * 2 * np.pi / n,
        positive=(degree * (degree + 1) + order)[valid],
        negative=(degree * (degree + 1) - order)[valid],
        valid=valid,
        sign=np.where(order % 2 == 0, 1.0, -1.0)[valid],
    )


def numpy_sh_coefficients(grid: FloatArray, tables: ShTables) -> ComplexArray:
    bandwidth = tables.d0.shape[0]
    spectrum = np.fft.rfft(grid, axis=1)[:, :bandwidth] * tables.scale[:, None]  # [j, m]
    # c[m, l] = sum_j d0[m, l, j] spectrum[j, m]
    c = np.einsum("mlj,jm->ml", tables.d0, spectrum)[tables.valid]
    out = np.empty(bandwidth * bandwidth, dtype=np.complex128)
    out[tables.negative] = np.conj(c) * tables.sign
    out[tables.positive] = c
    return out


def sh_case(repeats: int, rng: np.random.Generator) -> list[Row]:
    grid = egi(clustered_normals(rng), SH_BANDWIDTH)
    tables = sh_tables(SH_BANDWIDTH)
    expected = sh_coefficients(grid)
    got = numpy_sh_coefficients(grid, tables)
    scale = float(np.max(np.abs(expected)))
    error = float(np.max(np.abs(got - expected)))
    check(error <= 1e-9 * scale, f"SH numpy baseline off by {error:.3g} of {scale:.3g}")
    timings = interleaved(
        lambda: sh_coefficients(grid), lambda: numpy_sh_coefficients(grid, tables), repeats
    )
    return [Row(f"sh_coefficients B={SH_BANDWIDTH}", *timings, None)]


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--repeats", type=int, default=15, help="timed runs per case")
    parser.add_argument(
        "--quick", action="store_true", help=f"smoke run: {QUICK_REPEATS} repeats per case"
    )
    args = parser.parse_args(argv)
    repeats = QUICK_REPEATS if args.quick else max(1, args.repeats)

    threads = {k: os.environ[k] for k in sorted(os.environ) if k.endswith("NUM_THREADS")}
    print(
        f"spectele {getattr(spectele, '__version__', '?')}, numpy {np.__version__}, "
        f"python {platform.python_version()}, {os.cpu_count()} CPUs"
        + (f", {threads}" if threads else "")
    )
    rng = np.random.default_rng(20240601)
    wall = time.perf_counter()
    rows: list[Row] = []
    for bandwidth in SO3_BANDWIDTHS:
        rows += so3_case(bandwidth, repeats, rng)
    rows += phase_case(repeats, rng)
    rows += sh_case(repeats, rng)
    print("all baselines agree with spectele (SO(3), SH to 1e-9 relative; same peak index)")

    print_table(rows, repeats)
    print()
    print(
        "first call = one cold so3_correlation in this process (builds Wigner table); "
        "numpy d tables are precomputed outside the timed region"
    )
    print(SOFT_REFERENCE)
    print_summary(rows)
    print(f"\nwall time {time.perf_counter() - wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Find the rotation between two clouds of normals from their EGIs alone.

Samples a mustard-bottle-like object, turns its normals by a known rotation,
and reads the rotation off the peak of the SO(3) correlation of the two EGIs.

Run: python examples/rotation_from_egi.py
"""

from __future__ import annotations

import numpy as np
from spectele import shapes, spectral


def main() -> None:
    bandwidth = 64
    normals = shapes.mustard_bottle().sample(20000, seed=0).normals
    R0 = spectral.euler_zyz_to_matrix(0.8, 1.9, 3.3)
    f_lm = spectral.sh_coefficients(spectral.egi(normals @ R0.T, bandwidth))
    g_lm = spectral.sh_coefficients(spectral.egi(normals, bandwidth))
    peaks = spectral.rotation_peaks(spectral.so3_correlation(f_lm, g_lm), max_peaks=3)
    error = np.degrees(np.arccos(np.clip((np.trace(peaks.rotations[0].T @ R0) - 1) / 2, -1, 1)))
    print(f"true ZYZ angles:  {np.round([0.8, 1.9, 3.3], 3)}")
    print(f"found ZYZ angles: {np.round(peaks.euler_zyz[0], 3)}  (error {error:.2f} deg)")


if __name__ == "__main__":
    main()

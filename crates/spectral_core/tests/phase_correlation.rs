//! End-to-end checks of the R^3 translation search: voxelize, 3-D FFT,
//! phase correlation and sub-voxel peak refinement.

// Per-axis loops index several arrays at once; iterators would obscure that.
#![allow(clippy::needless_range_loop)]

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::fft3::{Fft3Plan, FftFloat};
use spectral_core::phase_correlation::{
    phase_correlate, phase_correlation, phase_correlation_grids, TranslationPeak, VoxelSpectrum,
};
use spectral_core::voxel::{voxelize, VoxelGridSpec};
use spectral_core::SpectralError;

fn random_grid(len: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..len).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

/// `f[x] = g[x - t]` with cyclic indices.
fn circular_shift(g: &[f64], [nx, ny, nz]: [usize; 3], t: [i64; 3]) -> Vec<f64> {
    let wrap = |i: usize, s: i64, n: usize| (i as i64 - s).rem_euclid(n as i64) as usize;
    let mut f = vec![0.0; g.len()];
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                let src = (wrap(x, t[0], nx) * ny + wrap(y, t[1], ny)) * nz + wrap(z, t[2], nz);
                f[(x * ny + y) * nz + z] = g[src];
            }
        }
    }
    f
}

/// Exact Fourier shift of a random grid by fractional `t` voxels (Nyquist
/// bins of even axes are zeroed in both so the shift is well defined).
/// Returns `(f, g)` with `f(x) = g(x - t)`.
fn fourier_shifted_pair(shape: [usize; 3], t: [f64; 3], seed: u64) -> (Vec<f64>, Vec<f64>) {
    let [nx, ny, nz] = shape;
    let plan = Fft3Plan::<f64>::new(shape).unwrap();
    let mut g_spec = plan.forward(&random_grid(plan.len(), seed)).unwrap();
    let signed = |k: usize, n: usize| {
        if 2 * k > n {
            k as f64 - n as f64
        } else {
            k as f64
        }
    };
    let nyquist = |k: usize, n: usize| n.is_multiple_of(2) && 2 * k == n;
    let mut f_spec = g_spec.clone();
    for kz in 0..nz / 2 + 1 {
        for ky in 0..ny {
            for kx in 0..nx {
                let i = g_spec.index_of(kx, ky, kz).unwrap();
                if nyquist(kx, nx) || nyquist(ky, ny) || nyquist(kz, nz) {
                    g_spec.data_mut()[i] = Complex64::new(0.0, 0.0);
                    f_spec.data_mut()[i] = Complex64::new(0.0, 0.0);
                    continue;
                }
                let phase = -2.0
                    * std::f64::consts::PI
                    * (signed(kx, nx) * t[0] / nx as f64
                        + signed(ky, ny) * t[1] / ny as f64
                        + kz as f64 * t[2] / nz as f64);
                f_spec.data_mut()[i] = g_spec.data()[i] * Complex64::from_polar(1.0, phase);
            }
        }
    }
    (
        plan.inverse(&f_spec).unwrap(),
        plan.inverse(&g_spec).unwrap(),
    )
}

#[test]
fn integer_circular_shift_is_recovered_exactly() {
    for (shape, t) in [
        ([32, 30, 36], [5, -7, 11]),
        ([17, 24, 9], [-8, 11, -4]),
        ([16, 16, 16], [0, 0, 0]),
    ] {
        let g = random_grid(shape.iter().product(), 1);
        let f = circular_shift(&g, shape, t);
        let (delta, peak) = phase_correlation_grids(&f, &g, shape).unwrap();
        assert_eq!(delta.len(), g.len());
        for axis in 0..3 {
            assert!(
                (peak.shift_voxels[axis] - t[axis] as f64).abs() < 1e-9,
                "{shape:?}: {peak:?}"
            );
        }
        assert!((peak.delta_max - 1.0).abs() < 1e-9, "{peak:?}");
    }
}

#[test]
fn fractional_fourier_shift_is_recovered_below_a_twentieth_voxel() {
    let t = [2.3, -4.6, 7.25];
    for shape in [[31, 27, 25], [32, 30, 36]] {
        let (f, g) = fourier_shifted_pair(shape, t, 2);
        let (_, peak) = phase_correlation_grids(&f, &g, shape).unwrap();
        for axis in 0..3 {
            assert!(
                (peak.shift_voxels[axis] - t[axis]).abs() < 0.05,
                "{shape:?}: {peak:?}"
            );
        }
    }
}

#[test]
/// Unit-width blobs: wide enough that sampling is nearly a Fourier shift,
/// narrow enough that high-frequency bins keep a phase above rounding.
fn shifted_gaussian_blobs_are_located_below_a_twentieth_voxel() {
    let shape = [48, 40, 44];
    let t = [3.4, -2.7, 5.15];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let centres: Vec<[f64; 3]> = (0..6)
        .map(|_| {
            [
                rng.gen_range(12.0..30.0),
                rng.gen_range(12.0..26.0),
                rng.gen_range(12.0..26.0),
            ]
        })
        .collect();
    let sample = |offset: [f64; 3]| {
        let mut out = Vec::with_capacity(shape.iter().product());
        for x in 0..shape[0] {
            for y in 0..shape[1] {
                for z in 0..shape[2] {
                    let p = [x as f64, y as f64, z as f64];
                    let v: f64 = centres
                        .iter()
                        .map(|c| {
                            let d2: f64 = (0..3).map(|a| (p[a] - c[a] - offset[a]).powi(2)).sum();
                            (-d2 / 2.0).exp()
                        })
                        .sum();
                    out.push(v);
                }
            }
        }
        out
    };
    let g = sample([0.0; 3]);
    let f = sample(t);
    let (_, peak) = phase_correlation_grids(&f, &g, shape).unwrap();
    for axis in 0..3 {
        assert!((peak.shift_voxels[axis] - t[axis]).abs() < 0.05, "{peak:?}");
    }
    assert!(peak.delta_max > 0.5, "{peak:?}");
}

#[test]
fn voxelized_point_clouds_give_the_metric_translation() {
    let resolution = 0.05;
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    // Points at cell centres, so a whole-cell shift moves each exactly one cell.
    let model: Vec<[f64; 3]> = (0..400)
        .map(|_| {
            let mut c = |n: i64| (rng.gen_range(0..n) as f64 + 0.5) * resolution;
            [c(20), c(16), c(24)]
        })
        .collect();
    let cells = [6i64, -3, 4];
    let scene: Vec<[f64; 3]> = model
        .iter()
        .map(|p| std::array::from_fn(|a| p[a] + cells[a] as f64 * resolution))
        .collect();
    let spec = VoxelGridSpec::new([-0.5, -0.5, -0.5], resolution, [40, 36, 48]).unwrap();
    let f = voxelize(&scene, &spec).unwrap();
    let g = voxelize(&model, &spec).unwrap();
    assert_eq!((f.dropped, g.dropped), (0, 0));
    let peak = phase_correlation(&f, &g).unwrap();
    for axis in 0..3 {
        assert!(
            (peak.shift_voxels[axis] - cells[axis] as f64).abs() < 1e-9,
            "{peak:?}"
        );
        assert!((peak.translation[axis] - cells[axis] as f64 * resolution).abs() < 1e-9);
    }
    assert!((peak.delta_max - 1.0).abs() < 1e-9);
}

/// The peaks of one scene spectrum (precision `T`) against models that are
/// the scene shifted by known whole cells (resolution 0.1), with those shifts.
fn peaks_of_shifted_models<T: FftFloat>() -> Vec<(TranslationPeak, [i64; 3])> {
    let shape = [24, 20, 18];
    let spec = VoxelGridSpec::new([0.0; 3], 0.1, shape).unwrap();
    let g = random_grid(spec.len(), 5);
    let scene = VoxelSpectrum::<T>::from_values(spec, &g).unwrap();
    [[1i64, 2, 3], [-4, 0, 7], [11, -9, -8]]
        .into_iter()
        .map(|t| {
            // scene = model shifted by t, so the model is the scene shifted by -t.
            let model_values = circular_shift(&g, shape, [-t[0], -t[1], -t[2]]);
            let model = VoxelSpectrum::<T>::from_values(spec, &model_values).unwrap();
            (phase_correlate(&scene, &model).unwrap(), t)
        })
        .collect()
}

#[test]
fn one_scene_spectrum_serves_many_models() {
    for (peak, t) in peaks_of_shifted_models::<f64>() {
        for axis in 0..3 {
            assert!(
                (peak.shift_voxels[axis] - t[axis] as f64).abs() < 1e-9,
                "{peak:?}"
            );
            assert!((peak.translation[axis] - 0.1 * t[axis] as f64).abs() < 1e-9);
        }
    }
}

/// The pose search's single precision finds the shifts double precision does.
#[test]
fn single_precision_finds_the_same_shifts() {
    for (peak, t) in peaks_of_shifted_models::<f32>() {
        for axis in 0..3 {
            assert!(
                (peak.shift_voxels[axis] - t[axis] as f64).abs() < 1e-4,
                "{peak:?}"
            );
        }
        assert!((peak.delta_max - 1.0).abs() < 1e-4, "{peak:?}");
    }
}

#[test]
fn mismatches_and_bad_input_are_errors() {
    let a = VoxelGridSpec::new([0.0; 3], 0.1, [8, 8, 8]).unwrap();
    let b = VoxelGridSpec::new([0.0; 3], 0.1, [8, 8, 10]).unwrap();
    let c = VoxelGridSpec::new([0.0; 3], 0.2, [8, 8, 8]).unwrap();
    let sa = VoxelSpectrum::<f64>::from_values(a, &random_grid(a.len(), 6)).unwrap();
    let sb = VoxelSpectrum::<f64>::from_values(b, &random_grid(b.len(), 6)).unwrap();
    let sc = VoxelSpectrum::<f64>::from_values(c, &random_grid(c.len(), 6)).unwrap();
    assert!(matches!(
        phase_correlate(&sa, &sb),
        Err(SpectralError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        phase_correlate(&sa, &sc),
        Err(SpectralError::ShapeMismatch { .. })
    ));
    let grid = random_grid(512, 7);
    assert!(matches!(
        phase_correlation_grids(&grid, &grid[..511], [8, 8, 8]),
        Err(SpectralError::ShapeMismatch { .. })
    ));
    assert!(matches!(
        phase_correlation_grids(&grid[..511], &grid[..511], [8, 8, 8]),
        Err(SpectralError::ShapeMismatch { .. })
    ));
    let mut bad = grid.clone();
    bad[100] = f64::INFINITY;
    assert!(matches!(
        phase_correlation_grids(&grid, &bad, [8, 8, 8]),
        Err(SpectralError::NonFinite { index: 100, .. })
    ));
    assert!(matches!(
        phase_correlation_grids(&[], &[], [0, 8, 8]),
        Err(SpectralError::OutOfRange { .. })
    ));
    assert!(matches!(
        VoxelSpectrum::<f64>::from_values(a, &grid[..100]),
        Err(SpectralError::ShapeMismatch { .. })
    ));
    // A spec far beyond memory is refused before anything is allocated.
    assert!(matches!(
        VoxelGridSpec::new([0.0; 3], 1e-4, [200_000, 200_000, 200_000]),
        Err(SpectralError::TooLarge { .. })
    ));
    assert!(matches!(
        VoxelGridSpec::covering(&[[0.0; 3], [10.0; 3]], 1e-6, 4),
        Err(SpectralError::TooLarge { .. })
    ));
}

#[test]
fn empty_grid_gives_zero_peak_not_nan() {
    let zeros = vec![0.0; 6 * 6 * 6];
    let ones = random_grid(zeros.len(), 8);
    let (delta, peak) = phase_correlation_grids(&zeros, &ones, [6, 6, 6]).unwrap();
    assert!(delta.iter().all(|&v| v == 0.0));
    assert_eq!(peak.delta_max, 0.0);
    assert_eq!(peak.shift_voxels, [0.0; 3]);
}

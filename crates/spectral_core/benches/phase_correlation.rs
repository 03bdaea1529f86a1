//! Timing of the R^3 translation search: one phase correlation (two forward
//! FFTs, cross power spectrum, inverse FFT, peak search) and the forward FFT
//! alone, at 64^3 and 128^3; the pose search's step (scene spectrum reused)
//! in double and in single precision, side by side.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::fft3::Fft3Plan;
use spectral_core::phase_correlation::{phase_correlate, phase_correlation_grids, VoxelSpectrum};
use spectral_core::voxel::VoxelGridSpec;

/// A sparse occupancy grid, like a voxelized surface (about 5% occupied).
fn occupancy(len: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..len)
        .map(|_| if rng.gen_bool(0.05) { 1.0 } else { 0.0 })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("phase_correlation");
    group.sample_size(20);
    for n in [64usize, 128] {
        let shape = [n; 3];
        let f = occupancy(n * n * n, 1);
        let g = occupancy(n * n * n, 2);
        let plan = Fft3Plan::<f64>::cached(shape).unwrap();
        group.bench_with_input(BenchmarkId::new("forward_fft", n), &f, |b, f| {
            b.iter(|| plan.forward(black_box(f)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("full", n), &(&f, &g), |b, (f, g)| {
            b.iter(|| phase_correlation_grids(black_box(f), black_box(g), shape).unwrap())
        });
        // The pose search's inner step: scene spectrum reused, model transformed.
        let spec = VoxelGridSpec::new([0.0; 3], 0.01, shape).unwrap();
        let scene = VoxelSpectrum::<f64>::from_values(spec, &f).unwrap();
        group.bench_with_input(BenchmarkId::new("reused_scene", n), &g, |b, g| {
            b.iter(|| {
                let model = VoxelSpectrum::<f64>::from_values(spec, black_box(g)).unwrap();
                phase_correlate(&scene, &model).unwrap()
            })
        });
        // The same in single precision, as the pose search runs it.
        let scene_f32 = VoxelSpectrum::<f32>::from_values(spec, &f).unwrap();
        group.bench_with_input(BenchmarkId::new("reused_scene_f32", n), &g, |b, g| {
            b.iter(|| {
                let model = VoxelSpectrum::<f32>::from_values(spec, black_box(g)).unwrap();
                phase_correlate(&scene_f32, &model).unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

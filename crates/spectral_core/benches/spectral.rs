//! Micro-benchmarks of the S^2 / SO(3) machinery: the harmonic transform,
//! the SO(3) correlation at B = 16, 32, 64 (Wigner tables cached, as in use),
//! and the Wigner table build itself.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use num_complex::Complex64;
use spectral_core::{sht, so3_correlation::so3_correlation, wigner};

/// Coefficients of a smooth real test function (a few lobes), via the forward transform.
fn coefficients(bandwidth: usize, shift: f64) -> Vec<Complex64> {
    let n = 2 * bandwidth;
    let grid: Vec<f64> = (0..n * n)
        .map(|i| {
            let (j, k) = (i / n, i % n);
            let t = spectral_core::s2_grid::theta(j, bandwidth);
            let p = spectral_core::s2_grid::phi(k, bandwidth);
            (3.0 * t + shift).cos() * (2.0 * p).sin() + (t * p).sin()
        })
        .collect();
    sht::forward(&grid, bandwidth).unwrap()
}

fn bench_so3(c: &mut Criterion) {
    let mut group = c.benchmark_group("so3_correlation");
    group.sample_size(20);
    for bandwidth in [16, 32, 64] {
        let f = coefficients(bandwidth, 0.0);
        let g = coefficients(bandwidth, 0.4);
        wigner::table(bandwidth).unwrap();
        group.bench_with_input(
            BenchmarkId::from_parameter(bandwidth),
            &bandwidth,
            |b, _| b.iter(|| so3_correlation(&f, &g).unwrap()),
        );
    }
    group.finish();
}

fn bench_sht(c: &mut Criterion) {
    let mut group = c.benchmark_group("sh_forward");
    for bandwidth in [32, 64] {
        let n = 2 * bandwidth;
        let grid: Vec<f64> = (0..n * n).map(|i| (i as f64 * 0.37).sin()).collect();
        wigner::table(bandwidth).unwrap();
        group.bench_with_input(
            BenchmarkId::from_parameter(bandwidth),
            &bandwidth,
            |b, &bw| b.iter(|| sht::forward(&grid, bw).unwrap()),
        );
    }
    group.finish();
}

fn bench_wigner_table(c: &mut Criterion) {
    let mut group = c.benchmark_group("wigner_table_build");
    group.sample_size(10);
    for bandwidth in [32, 64] {
        group.bench_with_input(
            BenchmarkId::from_parameter(bandwidth),
            &bandwidth,
            |b, &bw| b.iter(|| wigner::WignerTable::new(bw).unwrap()),
        );
    }
    group.finish();
}

criterion_group!(benches, bench_so3, bench_sht, bench_wigner_table);
criterion_main!(benches);

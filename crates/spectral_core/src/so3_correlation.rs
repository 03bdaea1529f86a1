//! Correlation of two real functions on the sphere over all rotations (eq.
//! correlation_so3_simplified of the paper):
//! `C(R) = int f(x) conj(g(R^-1 x)) dx = sum_l sum_{m,m'} f_l^m conj(g_l^m') conj(D^l_{m m'}(R))`,
//! evaluated on the whole `(2B)^3` SOFT grid by the fast route of Kostelec and
//! Rockmore (2008): with `conj(D^l_{m m'}) = e^{i m alpha} d^l_{m m'}(beta) e^{i m' gamma}`,
//!
//! 1. a Wigner-d transform over `beta` per order pair:
//!    `S_{m m'}(beta_j) = sum_l f_l^m conj(g_l^m') d^l_{m m'}(beta_j)`,
//! 2. per `beta_j`, a 2-D inverse FFT over `(m, m')` to `(alpha, gamma)`.
//!
//! Both functions are real, so `S_{-m,-m'} = conj(S_{m m'})` and `C` is real:
//! only `m' >= 0` is computed and the last FFT is complex-to-real. The table
//! holds `d^l_{m m'}` for `m >= m' >= 0` only; the other quadrants come from
//! `d_{m' m} = (-1)^{m-m'} d_{m m'}` and `d_{-m m'}(beta) = (-1)^{l+m'} d_{m m'}(pi - beta)`,
//! the latter a reversal of the beta grid. Cost `O(B^4)` multiply-adds in
//! step 1 and `O(B^3 log B)` in step 2, both parallel over rayon's threads.

use num_complex::Complex64;
use rayon::prelude::*;
use realfft::RealFftPlanner;
use rustfft::FftPlanner;

use crate::error::{Result, SpectralError};
use crate::euler::{grid_alpha, grid_beta, zyz_to_matrix, Matrix3};
use crate::sht::{check_real_function, coefficient_index};
use crate::wigner::{self, pair_count, pair_orders};

/// A real function sampled on the SOFT grid of SO(3): `values[(a * 2B + j) * 2B + c]`
/// is its value at `(alpha_a, beta_j, gamma_c)`.
#[derive(Debug, Clone)]
pub struct So3Grid {
    pub bandwidth: usize,
    pub values: Vec<f64>,
}

impl So3Grid {
    /// Number of samples along each Euler angle (`2B`).
    pub fn side(&self) -> usize {
        2 * self.bandwidth
    }

    /// Value at grid indices `(a, j, c)` of `(alpha, beta, gamma)`.
    pub fn at(&self, a: usize, j: usize, c: usize) -> f64 {
        let n = self.side();
        self.values[(a * n + j) * n + c]
    }

    /// The rotation `Rz(alpha_a) Ry(beta_j) Rz(gamma_c)` of grid indices `(a, j, c)`.
    pub fn rotation(&self, a: usize, j: usize, c: usize) -> Matrix3 {
        zyz_to_matrix(
            grid_alpha(a, self.bandwidth),
            grid_beta(j, self.bandwidth),
            grid_alpha(c, self.bandwidth),
        )
    }
}

/// Consecutive betas (or alphas) handled by one task of the FFT stages: one
/// cache line of f64.
const CHUNK: usize = 8;

/// Where a Wigner-d row block of pair `(m, m')` lands in the `(m, m')` plane.
#[derive(Clone, Copy)]
struct Target {
    m: i64,
    mp: usize,
    /// Read the block at the reflected colatitude `pi - beta`.
    mirrored: bool,
    /// Sign at even degree; odd degrees flip it when `alternating`.
    sign: f64,
    alternating: bool,
}

/// The (up to four) targets in the half plane `m' >= 0` served by the table
/// block of `m >= m' >= 0`; each half-plane pair is served exactly once.
fn targets(m: usize, mp: usize) -> Vec<Target> {
    let (mi, mpi) = (m as i64, mp as i64);
    let parity = |k: i64| if k.rem_euclid(2) == 0 { 1.0 } else { -1.0 };
    let mut list = vec![Target {
        m: mi,
        mp,
        mirrored: false,
        sign: 1.0,
        alternating: false,
    }];
    if m != mp {
        list.push(Target {
            m: mpi,
            mp: m,
            mirrored: false,
            sign: parity(mi - mpi),
            alternating: false,
        });
    }
    if m != 0 {
        list.push(Target {
            m: -mi,
            mp,
            mirrored: true,
            sign: parity(mpi),
            alternating: true,
        });
    }
    if m != mp && mp != 0 {
        list.push(Target {
            m: -mpi,
            mp: m,
            mirrored: true,
            sign: parity(mpi),
            alternating: true,
        });
    }
    list
}

/// Sums over degrees of one pair block: `out[k][j] = sum_l h[l][k] block[l][j]`
/// with `k < 4` the real and `4 <= k < 8` the imaginary parts of four targets.
#[inline(always)]
fn degree_sums<const FUSED: bool>(h: &[[f64; 8]], block: &[f64], n_beta: usize, out: &mut [f64]) {
    for jb in (0..n_beta).step_by(4) {
        let mut acc = [[0.0f64; 4]; 8];
        for (l, hl) in h.iter().enumerate() {
            let t = &block[l * n_beta + jb..l * n_beta + jb + 4];
            for k in 0..8 {
                for q in 0..4 {
                    acc[k][q] = if FUSED {
                        hl[k].mul_add(t[q], acc[k][q])
                    } else {
                        acc[k][q] + hl[k] * t[q]
                    };
                }
            }
        }
        for (k, values) in acc.iter().enumerate() {
            out[k * n_beta + jb..k * n_beta + jb + 4].copy_from_slice(values);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn degree_sums_avx2(h: &[[f64; 8]], block: &[f64], n_beta: usize, out: &mut [f64]) {
    degree_sums::<true>(h, block, n_beta, out);
}

/// [`degree_sums`] with the widest instructions this processor has.
fn degree_sums_dispatch(h: &[[f64; 8]], block: &[f64], n_beta: usize, out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the features the function was compiled for are present.
        unsafe { degree_sums_avx2(h, block, n_beta, out) };
        return;
    }
    degree_sums::<false>(h, block, n_beta, out);
}

/// `C(R)` on the SOFT grid for the coefficients `f` and `g` of two real
/// functions of the same bandwidth (see the module documentation).
pub fn so3_correlation(f: &[Complex64], g: &[Complex64]) -> Result<So3Grid> {
    let bandwidth = check_real_function(f)?;
    if g.len() != f.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "second coefficient set",
            expected: format!(
                "{} values (the bandwidth of the first, {bandwidth})",
                f.len()
            ),
            got: format!("{} values", g.len()),
        });
    }
    check_real_function(g)?;
    let n = 2 * bandwidth;
    crate::memory::ensure_fits("the SO(3) correlation", (3 * n * n * n * 8) as u64)?;
    let table = wigner::table(bandwidth)?;

    // Step 1: degree sums of every pair block, for its four targets.
    let block_len = 8 * n;
    let mut sums = vec![0.0; pair_count(bandwidth) * block_len];
    sums.par_chunks_mut(block_len)
        .enumerate()
        .for_each_init(Vec::new, |h, (pair, out)| {
            let (m, mp) = pair_orders(pair);
            h.clear();
            h.resize(bandwidth - m, [0.0; 8]);
            for (k, target) in targets(m, mp).iter().enumerate() {
                for (offset, hl) in h.iter_mut().enumerate() {
                    let l = m + offset;
                    let sign = if target.alternating && l % 2 == 1 {
                        -target.sign
                    } else {
                        target.sign
                    };
                    let product = f[coefficient_index(l, target.m)]
                        * g[coefficient_index(l, target.mp as i64)].conj()
                        * sign;
                    hl[k] = product.re;
                    hl[4 + k] = product.im;
                }
            }
            degree_sums_dispatch(h, table.pair_block(m, mp), n, out);
        });

    // Step 2a: per beta_j, place S_{m m'} in rows m' with m along the row, and
    // inverse-FFT each row over m to alpha: slab_j[m'][alpha]. Tasks take
    // CHUNK consecutive betas so that every cache line of `sums` read serves all.
    let fft_m = FftPlanner::<f64>::new().plan_fft_inverse(n);
    let all_targets: Vec<Vec<Target>> = (0..pair_count(bandwidth))
        .map(|pair| {
            let (m, mp) = pair_orders(pair);
            targets(m, mp)
        })
        .collect();
    let zero = Complex64::new(0.0, 0.0);
    let slab_len = bandwidth * n;
    let chunk = CHUNK.min(n);
    let mut slabs = vec![zero; n * slab_len];
    slabs
        .par_chunks_mut(chunk * slab_len)
        .enumerate()
        .for_each_init(
            || vec![zero; fft_m.get_inplace_scratch_len()],
            |scratch, (chunk_index, chunk_slabs)| {
                let j0 = chunk_index * chunk;
                for (pair, pair_targets) in all_targets.iter().enumerate() {
                    let block = &sums[pair * block_len..(pair + 1) * block_len];
                    for (k, target) in pair_targets.iter().enumerate() {
                        let column = target.mp * n + target.m.rem_euclid(n as i64) as usize;
                        let (re, im) =
                            (&block[k * n..(k + 1) * n], &block[(4 + k) * n..(5 + k) * n]);
                        for (dj, slab) in chunk_slabs.chunks_exact_mut(slab_len).enumerate() {
                            let j = j0 + dj;
                            let jj = if target.mirrored { n - 1 - j } else { j };
                            slab[column] = Complex64::new(re[jj], im[jj]);
                        }
                    }
                }
                fft_m.process_with_scratch(chunk_slabs, scratch);
            },
        );

    // Step 2b: per alpha, the complex-to-real FFT over m' to gamma for every
    // beta; tasks take CHUNK consecutive alphas for the same cache reuse.
    let fft_mp = RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let mut values = vec![0.0; n * n * n];
    values
        .par_chunks_mut(chunk * n * n)
        .enumerate()
        .for_each_init(
            || (fft_mp.make_input_vec(), fft_mp.make_scratch_vec()),
            |(spectrum, scratch), (chunk_index, out)| {
                let a0 = chunk_index * chunk;
                for j in 0..n {
                    let slab = &slabs[j * slab_len..(j + 1) * slab_len];
                    for (da, out_a) in out.chunks_exact_mut(n * n).enumerate() {
                        for (mp, bin) in spectrum.iter_mut().enumerate().take(bandwidth) {
                            *bin = slab[mp * n + a0 + da];
                        }
                        spectrum[bandwidth] = zero;
                        // Exactly real for real functions; drop the rounding residue.
                        spectrum[0].im = 0.0;
                        fft_mp
                            .process_with_scratch(spectrum, &mut out_a[j * n..(j + 1) * n], scratch)
                            .expect("buffer sizes come from the plan");
                    }
                }
            },
        );
    Ok(So3Grid { bandwidth, values })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_cover_the_half_plane_once() {
        let bandwidth = 16i64;
        let mut seen = std::collections::HashSet::new();
        for pair in 0..pair_count(bandwidth as usize) {
            let (m, mp) = pair_orders(pair);
            for t in targets(m, mp) {
                assert!(seen.insert((t.m, t.mp)), "({}, {}) twice", t.m, t.mp);
            }
        }
        assert_eq!(seen.len() as i64, (2 * bandwidth - 1) * bandwidth);
    }
}

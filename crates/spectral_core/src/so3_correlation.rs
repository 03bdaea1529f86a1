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

/// Degree sums of one pair over one beta chunk:
/// `acc[k][jj] = sum_l h[l][k] block[l][jj]`, where `k < 4` are the real and
/// `4 <= k < 8` the imaginary parts of the pair's four targets.
#[inline(always)]
fn degree_sums<const FUSED: bool>(
    h: &[[f64; 8]],
    block: &[f64],
    chunk_len: usize,
    acc: &mut [[f64; 8]; 8],
) {
    if chunk_len == 8 {
        // Two halves of four betas: eight 4-wide accumulators each fit the registers.
        for half in 0..2 {
            let mut sums = [[0.0f64; 4]; 8];
            for (hl, row) in h.iter().zip(block.chunks_exact(8)) {
                let t = &row[4 * half..4 * half + 4];
                for k in 0..8 {
                    for q in 0..4 {
                        sums[k][q] = if FUSED {
                            hl[k].mul_add(t[q], sums[k][q])
                        } else {
                            sums[k][q] + hl[k] * t[q]
                        };
                    }
                }
            }
            for k in 0..8 {
                acc[k][4 * half..4 * half + 4].copy_from_slice(&sums[k]);
            }
        }
    } else {
        for row in acc.iter_mut() {
            row.fill(0.0);
        }
        for (hl, row) in h.iter().zip(block.chunks_exact(chunk_len)) {
            for k in 0..8 {
                for (jj, &t) in row.iter().enumerate() {
                    acc[k][jj] += hl[k] * t;
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn degree_sums_avx2(h: &[[f64; 8]], block: &[f64], chunk_len: usize, acc: &mut [[f64; 8]; 8]) {
    degree_sums::<true>(h, block, chunk_len, acc);
}

/// [`degree_sums`] with the widest instructions this processor has.
fn degree_sums_dispatch(h: &[[f64; 8]], block: &[f64], chunk_len: usize, acc: &mut [[f64; 8]; 8]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the features the function was compiled for are present.
        unsafe { degree_sums_avx2(h, block, chunk_len, acc) };
        return;
    }
    degree_sums::<false>(h, block, chunk_len, acc);
}

/// Rows of the output written by parallel tasks, each row by exactly one task:
/// a task owns a set of betas, and the output is laid out `[alpha][beta][gamma]`,
/// so its rows are strided and cannot be handed out as contiguous chunks.
struct DisjointRows<'a> {
    start: *mut f64,
    row_len: usize,
    rows: usize,
    _buffer: std::marker::PhantomData<&'a mut [f64]>,
}

// SAFETY: tasks write disjoint rows (see `write`), so sharing the pointer is sound.
unsafe impl Sync for DisjointRows<'_> {}

impl<'a> DisjointRows<'a> {
    fn new(buffer: &'a mut [f64], row_len: usize) -> Self {
        Self {
            start: buffer.as_mut_ptr(),
            row_len,
            rows: buffer.len() / row_len,
            _buffer: std::marker::PhantomData,
        }
    }

    /// Copies `data` into row `row`.
    ///
    /// # Safety
    /// No other thread may write the same row concurrently.
    unsafe fn write(&self, row: usize, data: &[f64]) {
        assert!(row < self.rows && data.len() == self.row_len);
        // SAFETY: the row lies inside the buffer (checked above) and, by the
        // caller's contract, no one else touches it meanwhile.
        unsafe {
            std::ptr::copy_nonoverlapping(
                data.as_ptr(),
                self.start.add(row * self.row_len),
                self.row_len,
            )
        };
    }
}

/// `C(R)` on the SOFT grid for the coefficients `f` and `g` of two real
/// functions of the same bandwidth (see the module documentation).
///
/// One parallel task per pair of mirrored beta chunks (`beta` and `pi - beta`
/// share table blocks): it sums the degrees of every order pair for its betas,
/// then runs both FFTs and writes its rows of the output.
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
    crate::memory::ensure_fits("the SO(3) correlation", (n * n * n * 8) as u64)?;
    let table = wigner::table(bandwidth)?;
    let chunk_len = table.chunk_len();
    let n_chunks = table.chunk_count();

    // Products f_l^m conj(g_l^m') with the signs of the symmetries, per table row.
    let all_targets: Vec<Vec<Target>> = (0..pair_count(bandwidth))
        .map(|pair| {
            let (m, mp) = pair_orders(pair);
            targets(m, mp)
        })
        .collect();
    let mut h = vec![[0.0f64; 8]; table.rows_per_chunk()];
    for (pair, pair_targets) in all_targets.iter().enumerate() {
        let (m, _) = pair_orders(pair);
        for (offset, hl) in h[table.pair_rows(pair)].iter_mut().enumerate() {
            let l = m + offset;
            for (k, target) in pair_targets.iter().enumerate() {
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
    }

    let fft_m = FftPlanner::<f64>::new().plan_fft_inverse(n);
    let fft_mp = RealFftPlanner::<f64>::new().plan_fft_inverse(n);
    let zero = Complex64::new(0.0, 0.0);
    let slab_len = bandwidth * n;
    let mut values = vec![0.0; n * n * n];
    let rows = DisjointRows::new(&mut values, n);
    (0..n_chunks / 2).into_par_iter().for_each_init(
        || {
            (
                vec![zero; 2 * chunk_len * slab_len],
                vec![zero; fft_m.get_inplace_scratch_len()],
                fft_mp.make_input_vec(),
                fft_mp.make_output_vec(),
                fft_mp.make_scratch_vec(),
            )
        },
        |(slabs, scratch, spectrum, row, c2r_scratch), chunk| {
            let mirror = n_chunks - 1 - chunk;
            // Slab s holds S_{m m'} at beta s of this task, rows m', columns m mod 2B.
            slabs.fill(zero);
            let (mut own, mut other) = ([[0.0; 8]; 8], [[0.0; 8]; 8]);
            for (pair, pair_targets) in all_targets.iter().enumerate() {
                let hp = &h[table.pair_rows(pair)];
                degree_sums_dispatch(hp, table.chunk_block(chunk, pair), chunk_len, &mut own);
                degree_sums_dispatch(hp, table.chunk_block(mirror, pair), chunk_len, &mut other);
                for (k, target) in pair_targets.iter().enumerate() {
                    let column = target.mp * n + target.m.rem_euclid(n as i64) as usize;
                    for jj in 0..chunk_len {
                        // A mirrored target at beta reads the block at pi - beta.
                        let (here, there) = if target.mirrored {
                            let rj = chunk_len - 1 - jj;
                            (
                                Complex64::new(other[k][rj], other[4 + k][rj]),
                                Complex64::new(own[k][rj], own[4 + k][rj]),
                            )
                        } else {
                            (
                                Complex64::new(own[k][jj], own[4 + k][jj]),
                                Complex64::new(other[k][jj], other[4 + k][jj]),
                            )
                        };
                        slabs[jj * slab_len + column] = here;
                        slabs[(chunk_len + jj) * slab_len + column] = there;
                    }
                }
            }
            for (s, slab) in slabs.chunks_exact_mut(slab_len).enumerate() {
                let j = if s < chunk_len {
                    chunk * chunk_len + s
                } else {
                    mirror * chunk_len + s - chunk_len
                };
                // Over m to alpha, then complex-to-real over m' to gamma.
                fft_m.process_with_scratch(slab, scratch);
                for a in 0..n {
                    for (mp, bin) in spectrum.iter_mut().enumerate().take(bandwidth) {
                        *bin = slab[mp * n + a];
                    }
                    spectrum[bandwidth] = zero;
                    // Exactly real for real functions; drop the rounding residue.
                    spectrum[0].im = 0.0;
                    fft_mp
                        .process_with_scratch(spectrum, row, c2r_scratch)
                        .expect("buffer sizes come from the plan");
                    // SAFETY: row (a, j) belongs to the task that owns beta j.
                    unsafe { rows.write(a * n + j, row) };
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

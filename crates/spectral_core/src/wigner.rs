//! Wigner small-d functions `d^l_{m m'}(beta)`, in the convention
//! `D^l_{m m'}(alpha, beta, gamma) = e^{-i m alpha} d^l_{m m'}(beta) e^{-i m' gamma}`
//! (so `d^1_{1 0}(beta) = -sin(beta) / sqrt 2`, as in Varshalovich and SOFT).
//!
//! Values come from the three-term recurrence in the degree `l`, seeded at
//! `l = max(|m|, |m'|)` by the closed form evaluated in logarithms, which stays
//! accurate where factorials and powers of `sin(beta/2)` would overflow or
//! underflow. [`WignerTable`] holds the values of every order pair on the beta
//! grid of one bandwidth; it is built once and shared through [`table`].

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::s2_grid::{theta, validate_bandwidth};

/// `ln(n!)` by summation; exact enough (1e-15 relative) for the degrees used here.
fn ln_factorial(n: usize) -> f64 {
    (2..=n).map(|k| (k as f64).ln()).sum()
}

/// `d^l0_{m m'}(beta)` at the lowest degree `l0 = max(|m|, |m'|)`, from
/// `d^j_{j m'} = sqrt((2j)! / ((j+m')! (j-m')!)) cos(b/2)^{j+m'} (-sin(b/2))^{j-m'}`
/// and the symmetries `d_{m m'} = (-1)^{m-m'} d_{m' m} = (-1)^{m-m'} d_{-m -m'}`.
fn seed(m: i64, mp: i64, beta: f64) -> f64 {
    // Reduce to d^j_{j n} with j = l0 >= |n|, keeping track of the sign.
    let (j, n, mut sign) = if m >= mp.abs() {
        (m, mp, 1.0)
    } else if -m >= mp.abs() {
        (-m, -mp, parity(m - mp))
    } else if mp >= m.abs() {
        (mp, m, parity(m - mp))
    } else {
        (-mp, -m, 1.0)
    };
    let exp_cos = (j + n) as usize;
    let exp_sin = (j - n) as usize;
    if exp_sin % 2 == 1 {
        sign = -sign;
    }
    let half = 0.5 * beta;
    let mut log_value =
        0.5 * (ln_factorial(2 * j as usize) - ln_factorial(exp_cos) - ln_factorial(exp_sin));
    let (c, s) = (half.cos(), half.sin());
    if c < 0.0 && exp_cos % 2 == 1 {
        sign = -sign;
    }
    if s < 0.0 && exp_sin % 2 == 1 {
        sign = -sign;
    }
    if exp_cos > 0 {
        log_value += exp_cos as f64 * c.abs().ln();
    }
    if exp_sin > 0 {
        log_value += exp_sin as f64 * s.abs().ln();
    }
    sign * log_value.exp()
}

/// `(-1)^k` as a float.
fn parity(k: i64) -> f64 {
    if k.rem_euclid(2) == 0 {
        1.0
    } else {
        -1.0
    }
}

/// Coefficients `(a, b, c)` of the step `d^{l+1} = a (cos(beta) - b) d^l - c d^{l-1}`
/// for the order pair `(m, m')`, valid for `l >= max(|m|, |m'|, 1)`.
fn recurrence_step(l: i64, m: i64, mp: i64) -> (f64, f64, f64) {
    let (lf, m2, mp2) = (l as f64, (m * m) as f64, (mp * mp) as f64);
    let next = (((lf + 1.0).powi(2) - m2) * ((lf + 1.0).powi(2) - mp2)).sqrt();
    let prev = ((lf * lf - m2) * (lf * lf - mp2)).sqrt();
    let a = (2.0 * lf + 1.0) * (lf + 1.0) / next;
    let b = (m * mp) as f64 / (lf * (lf + 1.0));
    let c = (lf + 1.0) * prev / (lf * next);
    (a, b, c)
}

/// `d^l_{m m'}(beta)` for `l = max(|m|,|m'|) .. lmax` (inclusive), written to `out`
/// (one value per degree, lowest first).
fn degree_run(m: i64, mp: i64, beta: f64, lmax: i64, out: &mut [f64]) {
    let l0 = m.abs().max(mp.abs());
    debug_assert_eq!(out.len() as i64, lmax - l0 + 1);
    let cos_beta = beta.cos();
    let mut prev = 0.0;
    let mut cur = seed(m, mp, beta);
    out[0] = cur;
    for (offset, l) in (l0..lmax).enumerate() {
        let next = if l == 0 {
            // d^1_{00} = cos(beta); the general step divides by l.
            cos_beta
        } else {
            let (a, b, c) = recurrence_step(l, m, mp);
            a * (cos_beta - b) * cur - c * prev
        };
        prev = cur;
        cur = next;
        out[offset + 1] = cur;
    }
}

/// The matrix `d^l_{m m'}(beta)` for `-l <= m, m' <= l`, row-major with row
/// `m + l` and column `m' + l` (`(2l+1)^2` values).
pub fn wigner_d_matrix(l: usize, beta: f64) -> Result<Vec<f64>> {
    if !beta.is_finite() {
        return Err(SpectralError::NonFinite {
            what: "beta",
            index: 0,
        });
    }
    if l > 4096 {
        return Err(SpectralError::OutOfRange {
            what: "degree l",
            accepted: "between 0 and 4096".into(),
            got: l.to_string(),
        });
    }
    let li = l as i64;
    let size = 2 * l + 1;
    let mut matrix = vec![0.0; size * size];
    let mut run = vec![0.0; size];
    for m in -li..=li {
        for mp in -li..=li {
            let l0 = m.abs().max(mp.abs());
            let values = &mut run[..(li - l0 + 1) as usize];
            degree_run(m, mp, beta, li, values);
            matrix[(m + li) as usize * size + (mp + li) as usize] = values[values.len() - 1];
        }
    }
    Ok(matrix)
}

/// Values of `d^l_{m m'}(beta_j)` for one bandwidth `B`: every order pair
/// `B > m >= m' >= 0` (the others follow by symmetry), every degree
/// `m <= l < B`, every grid colatitude `beta_j = pi (2j+1) / 4B`, `j < 2B`.
///
/// Layout: the betas are cut into chunks of [`WignerTable::chunk_len`]
/// consecutive values (one cache line); chunk-major, then pair, then degree,
/// then the betas of the chunk. A task of the correlation that owns a chunk
/// thus streams one contiguous stretch of the table.
#[derive(Debug)]
pub struct WignerTable {
    bandwidth: usize,
    chunk_len: usize,
    /// First row (degree `m` of the pair) of each pair within a chunk; one
    /// more entry at the end holds the row count of a chunk.
    pair_row_start: Vec<usize>,
    values: Vec<f64>,
}

impl WignerTable {
    /// Tabulates the values for `bandwidth` (parallel over order pairs).
    pub fn new(bandwidth: usize) -> Result<Self> {
        validate_bandwidth(bandwidth)?;
        let n_beta = 2 * bandwidth;
        let chunk_len = (n_beta / 2).min(8);
        let mut pair_row_start = Vec::with_capacity(pair_count(bandwidth) + 1);
        let mut rows = 0;
        for m in 0..bandwidth {
            for _mp in 0..=m {
                pair_row_start.push(rows);
                rows += bandwidth - m;
            }
        }
        pair_row_start.push(rows);
        crate::memory::ensure_fits("the Wigner d table", (rows * n_beta * 8) as u64)?;
        let betas: Vec<f64> = (0..n_beta).map(|j| theta(j, bandwidth)).collect();
        // Degree runs per pair, computed in parallel, then placed in chunk layout.
        let runs: Vec<Vec<f64>> = (0..pair_count(bandwidth))
            .into_par_iter()
            .map(|pair| {
                let (m, mp) = pair_orders(pair);
                let degrees = bandwidth - m;
                let mut run = vec![0.0; degrees * n_beta]; // [j][l]
                for (j, &beta) in betas.iter().enumerate() {
                    let out = &mut run[j * degrees..(j + 1) * degrees];
                    degree_run(m as i64, mp as i64, beta, bandwidth as i64 - 1, out);
                }
                run
            })
            .collect();
        let mut values = vec![0.0; rows * n_beta];
        values
            .par_chunks_mut(rows * chunk_len)
            .enumerate()
            .for_each(|(chunk, block)| {
                for (pair, run) in runs.iter().enumerate() {
                    let degrees = pair_row_start[pair + 1] - pair_row_start[pair];
                    for offset in 0..degrees {
                        let row = (pair_row_start[pair] + offset) * chunk_len;
                        for jj in 0..chunk_len {
                            let j = chunk * chunk_len + jj;
                            block[row + jj] = run[j * degrees + offset];
                        }
                    }
                }
            });
        Ok(Self {
            bandwidth,
            chunk_len,
            pair_row_start,
            values,
        })
    }

    /// The bandwidth this table was made for.
    pub fn bandwidth(&self) -> usize {
        self.bandwidth
    }

    /// Consecutive betas per chunk (8, or `B` for `B < 8`).
    pub fn chunk_len(&self) -> usize {
        self.chunk_len
    }

    /// Number of beta chunks (`2B / chunk_len`, always even).
    pub fn chunk_count(&self) -> usize {
        2 * self.bandwidth / self.chunk_len
    }

    /// Rows of pair number `pair` within a chunk (one row per degree `l = m .. B-1`).
    pub fn pair_rows(&self, pair: usize) -> std::ops::Range<usize> {
        self.pair_row_start[pair]..self.pair_row_start[pair + 1]
    }

    /// Rows in one chunk, over all pairs.
    pub fn rows_per_chunk(&self) -> usize {
        self.pair_row_start[pair_count(self.bandwidth)]
    }

    /// `d^l_{m m'}(beta_j)` for the betas of `chunk`, pair number `pair`:
    /// `B - m` rows (degrees `l = m .. B-1`) of `chunk_len` values.
    pub fn chunk_block(&self, chunk: usize, pair: usize) -> &[f64] {
        let base = chunk * self.rows_per_chunk();
        let rows = self.pair_rows(pair);
        &self.values[(base + rows.start) * self.chunk_len..(base + rows.end) * self.chunk_len]
    }

    /// `d^l_{m m'}(beta_j)` for any orders `|m|, |m'| <= l < B`, read from the
    /// stored pairs through the symmetries of d.
    pub fn value(&self, l: usize, m: i64, mp: i64, j: usize) -> f64 {
        let n_beta = 2 * self.bandwidth;
        let (mut a, mut b, mut j, mut sign) = (m, mp, j, 1.0);
        if b < 0 {
            // d_{a b} = (-1)^(a-b) d_{-a -b}
            sign *= parity(a - b);
            (a, b) = (-a, -b);
        }
        if a < 0 {
            // d_{a b}(beta) = (-1)^(l+b) d_{-a b}(pi - beta)
            sign *= parity(l as i64 + b);
            a = -a;
            j = n_beta - 1 - j;
        }
        if a < b {
            // d_{a b} = (-1)^(a-b) d_{b a}
            sign *= parity(a - b);
            (a, b) = (b, a);
        }
        let (a, b) = (a as usize, b as usize);
        let chunk = j / self.chunk_len;
        let block = self.chunk_block(chunk, pair_index(a, b));
        sign * block[(l - a) * self.chunk_len + j % self.chunk_len]
    }

    /// Bytes held by the table.
    pub fn size_bytes(&self) -> usize {
        self.values.len() * std::mem::size_of::<f64>()
    }
}

/// Number of order pairs `B > m >= m' >= 0`.
pub fn pair_count(bandwidth: usize) -> usize {
    bandwidth * (bandwidth + 1) / 2
}

/// Position of pair `(m, m')` in the table's pair order (m-major).
pub fn pair_index(m: usize, mp: usize) -> usize {
    m * (m + 1) / 2 + mp
}

/// Inverse of [`pair_index`].
pub fn pair_orders(pair: usize) -> (usize, usize) {
    // Largest m with m (m + 1) / 2 <= pair.
    let mut m = (((8 * pair + 1) as f64).sqrt() as usize).saturating_sub(1) / 2;
    while (m + 1) * (m + 2) / 2 <= pair {
        m += 1;
    }
    while m * (m + 1) / 2 > pair {
        m -= 1;
    }
    (m, pair - m * (m + 1) / 2)
}

/// The shared table of `bandwidth`, built on first use and kept for the
/// lifetime of the process (tables are immutable, so sharing is free).
pub fn table(bandwidth: usize) -> Result<Arc<WignerTable>> {
    static CACHE: OnceLock<Mutex<HashMap<usize, Arc<WignerTable>>>> = OnceLock::new();
    validate_bandwidth(bandwidth)?;
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    // Holding the lock while building keeps two threads from building the same table.
    let mut tables = cache
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(table) = tables.get(&bandwidth) {
        return Ok(Arc::clone(table));
    }
    let table = Arc::new(WignerTable::new(bandwidth)?);
    tables.insert(bandwidth, Arc::clone(&table));
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, SQRT_2};

    fn d(l: usize, m: i64, mp: i64, beta: f64) -> f64 {
        let matrix = wigner_d_matrix(l, beta).unwrap();
        let size = 2 * l + 1;
        matrix[(m + l as i64) as usize * size + (mp + l as i64) as usize]
    }

    #[test]
    fn closed_forms_up_to_degree_two() {
        for &b in &[0.0, 0.3, 1.1, PI / 2.0, 2.5, PI] {
            let (c, s) = (b.cos(), b.sin());
            let expected: [(usize, i64, i64, f64); 14] = [
                (0, 0, 0, 1.0),
                (1, 0, 0, c),
                (1, 1, 1, (1.0 + c) / 2.0),
                (1, 1, 0, -s / SQRT_2),
                (1, 0, 1, s / SQRT_2),
                (1, 1, -1, (1.0 - c) / 2.0),
                (1, -1, 0, s / SQRT_2),
                (2, 2, 2, (1.0 + c).powi(2) / 4.0),
                (2, 2, 1, -s * (1.0 + c) / 2.0),
                (2, 2, 0, (3.0f64 / 8.0).sqrt() * s * s),
                (2, 1, 1, (1.0 + c) * (2.0 * c - 1.0) / 2.0),
                (2, 1, 0, -(1.5f64).sqrt() * s * c),
                (2, 0, 0, (3.0 * c * c - 1.0) / 2.0),
                (2, 1, -1, (1.0 - c) * (2.0 * c + 1.0) / 2.0),
            ];
            for (l, m, mp, value) in expected {
                let got = d(l, m, mp, b);
                assert!(
                    (got - value).abs() < 1e-14,
                    "d^{l}_{m},{mp}({b}) = {got}, want {value}"
                );
            }
        }
    }

    #[test]
    fn matrices_are_orthogonal() {
        for l in [3, 10, 40, 127] {
            for beta in [0.01, 0.7, 1.9, 3.1] {
                let matrix = wigner_d_matrix(l, beta).unwrap();
                let size = 2 * l + 1;
                for r in 0..size {
                    for s in 0..size {
                        let dot: f64 = (0..size)
                            .map(|k| matrix[r * size + k] * matrix[s * size + k])
                            .sum();
                        let want = if r == s { 1.0 } else { 0.0 };
                        assert!(
                            (dot - want).abs() < 1e-11,
                            "l={l} beta={beta} ({r},{s}) {dot}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn reflection_through_the_equator() {
        // d^l_{-m m'}(beta) = (-1)^(l+m') d^l_{m m'}(pi - beta): the correlation uses it.
        for (l, m, mp) in [(5usize, 3i64, 2i64), (6, 4, 0), (7, 1, 1), (9, 6, 3)] {
            let beta = 0.77;
            let lhs = d(l, -m, mp, beta);
            let rhs = parity(l as i64 + mp) * d(l, m, mp, PI - beta);
            assert!((lhs - rhs).abs() < 1e-13);
        }
    }

    #[test]
    fn table_matches_matrices_and_is_orthogonal_under_quadrature() {
        let bandwidth = 8;
        let table = WignerTable::new(bandwidth).unwrap();
        let weights = crate::s2_grid::quadrature_weights(bandwidth);
        let n_beta = 2 * bandwidth;
        for (m, mp) in [(0, 0), (3, 1), (7, 7), (5, 0)] {
            let rows: Vec<Vec<f64>> = (m..bandwidth)
                .map(|l| {
                    (0..n_beta)
                        .map(|j| table.value(l, m as i64, mp as i64, j))
                        .collect()
                })
                .collect();
            for l in m..bandwidth {
                let row = &rows[l - m];
                for (j, &value) in row.iter().enumerate() {
                    let want = d(l, m as i64, mp as i64, theta(j, bandwidth));
                    assert!((value - want).abs() < 1e-14);
                }
                // int_0^pi d^l d^l' sin = 2/(2l+1) delta_ll'
                for lp in m..bandwidth {
                    let other = &rows[lp - m];
                    let integral: f64 = (0..n_beta).map(|j| weights[j] * row[j] * other[j]).sum();
                    let want = if l == lp {
                        2.0 / (2 * l + 1) as f64
                    } else {
                        0.0
                    };
                    assert!((integral - want).abs() < 1e-13, "({m},{mp}) l={l} l'={lp}");
                }
            }
        }
    }

    #[test]
    fn symmetric_lookup_covers_every_order_pair() {
        let bandwidth = 8;
        let table = WignerTable::new(bandwidth).unwrap();
        for j in [0, 3, 12, 15] {
            for l in 0..bandwidth {
                let matrix = wigner_d_matrix(l, theta(j, bandwidth)).unwrap();
                let size = 2 * l + 1;
                let li = l as i64;
                for m in -li..=li {
                    for mp in -li..=li {
                        let want = matrix[(m + li) as usize * size + (mp + li) as usize];
                        assert!((table.value(l, m, mp, j) - want).abs() < 1e-14);
                    }
                }
            }
        }
    }

    #[test]
    fn pair_index_round_trips() {
        for pair in 0..pair_count(64) {
            let (m, mp) = pair_orders(pair);
            assert!(mp <= m);
            assert_eq!(pair_index(m, mp), pair);
        }
    }

    #[test]
    fn cache_returns_the_same_table() {
        let a = table(4).unwrap();
        let b = table(4).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        assert!(table(6).is_err());
    }
}

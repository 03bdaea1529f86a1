//! The R^3 translation search: phase correlation of two voxel grids (the
//! paper's cross_power_spectrum equation).
//!
//! With `F`, `G` the spectra of grids `f`, `g`, the normalised cross power
//! spectrum `C = F conj(G) / |F conj(G)|` keeps only the phase difference, and
//! its inverse FFT `delta` is (ideally) a unit impulse at the shift: if
//! `f(x) = g(x - t)`, `delta` peaks at `+t` with height 1. The peak is refined
//! below the voxel per axis with the estimator of Foroosh, Zerubia & Berthod
//! (2002), exact for the Dirichlet/sinc peak of a pure shift.

use std::sync::Arc;

use num_complex::Complex;
use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::fft3::{Fft3Plan, FftFloat, Spectrum3};
use crate::memory::ensure_fits;
use crate::voxel::{VoxelGrid, VoxelGridSpec};

/// Bins of `F conj(G)` smaller than this fraction of the largest one carry no
/// reliable phase (zeros of either spectrum up to rounding); they are set to 0.
const RELATIVE_MAGNITUDE_FLOOR: f64 = 1e-10;

/// Cells per rayon task in the peak search.
const PEAK_CHUNK: usize = 1 << 14;

/// Spectrum bins per rayon task in the normalisation of the cross power.
const NORMALISE_CHUNK: usize = 1 << 12;

/// A grid's spectrum computed once, with the spec it belongs to: the scene's
/// spectrum is correlated against hundreds of rotated model grids, so its FFT
/// must not be redone per model.
#[derive(Clone, Debug)]
pub struct VoxelSpectrum<T: FftFloat = f64> {
    spec: VoxelGridSpec,
    spectrum: Spectrum3<T>,
    plan: Arc<Fft3Plan<T>>,
}

impl<T: FftFloat> Drop for VoxelSpectrum<T> {
    /// Returns the spectrum's buffer to the plan: the next grid of this shape
    /// is transformed into it instead of into freshly faulted memory.
    fn drop(&mut self) {
        let data = std::mem::take(self.spectrum.data_vec_mut());
        self.plan
            .recycle_spectrum(Spectrum3::from_parts(self.spectrum.shape(), data));
    }
}

impl<T: FftFloat> VoxelSpectrum<T> {
    /// Transforms a voxel grid (its values must match its spec and be finite).
    pub fn new(grid: &VoxelGrid) -> Result<Self> {
        Self::from_values(grid.spec, &grid.values)
    }

    /// Transforms row-major `[x][y][z]` values laid out on `spec`.
    /// Errors: invalid spec, wrong length (`ShapeMismatch`), NaN/inf
    /// (`NonFinite`), insufficient memory (`TooLarge`).
    pub fn from_values(spec: VoxelGridSpec, values: &[f64]) -> Result<Self> {
        spec.validate()?;
        if values.len() != spec.len() {
            return Err(SpectralError::ShapeMismatch {
                what: "voxel values",
                expected: format!("{} values for shape {:?}", spec.len(), spec.shape),
                got: format!("{} values", values.len()),
            });
        }
        Self::transformed(spec, |plan| plan.forward(values))
    }

    /// Transforms the grid on `spec` that is 1.0 in the cells at the sorted,
    /// distinct linear indices `ones` and 0.0 elsewhere (see
    /// [`crate::voxel::occupied_cells`]), without building the dense grid.
    /// Errors: invalid spec, indices unsorted, repeated or out of range,
    /// insufficient memory.
    pub fn from_ones(spec: VoxelGridSpec, ones: &[usize]) -> Result<Self> {
        spec.validate()?;
        Self::transformed(spec, |plan| plan.forward_ones(ones))
    }

    /// The spectrum `transform` makes with the shared plan of `spec`'s shape.
    fn transformed(
        spec: VoxelGridSpec,
        transform: impl FnOnce(&Fft3Plan<T>) -> Result<Spectrum3<T>>,
    ) -> Result<Self> {
        let plan = Fft3Plan::cached(spec.shape)?;
        let spectrum = transform(&plan)?;
        Ok(Self {
            spec,
            spectrum,
            plan,
        })
    }

    /// The spec of the transformed grid.
    pub fn spec(&self) -> &VoxelGridSpec {
        &self.spec
    }

    /// The half spectrum (layout documented on [`Spectrum3`]).
    pub fn spectrum(&self) -> &Spectrum3<T> {
        &self.spectrum
    }
}

/// The best translation found by a phase correlation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TranslationPeak {
    /// Shift in voxels that maps the model (second) grid onto the scene
    /// (first) grid: `f(x) = g(x - t)` gives `+t`. Cyclic indices `s >= n/2`
    /// are read as `s - n`; sub-voxel refined.
    pub shift_voxels: [f64; 3],
    /// `shift_voxels * resolution`, in metres. When the two grids have
    /// different origins, add `scene.origin - model.origin` for the world
    /// translation.
    pub translation: [f64; 3],
    /// Height of the correlation peak: 1.0 for a pure integer shift, lower
    /// for partial overlap or noise; 0.0 when either grid is empty.
    pub delta_max: f64,
    /// Cyclic grid index of the peak cell.
    pub index: [usize; 3],
}

/// Phase correlation of a precomputed scene spectrum with a model spectrum.
/// Both must share shape and resolution (origins may differ), else
/// `ShapeMismatch`.
pub fn phase_correlate<T: FftFloat>(
    scene: &VoxelSpectrum<T>,
    model: &VoxelSpectrum<T>,
) -> Result<TranslationPeak> {
    let (delta, peak) = phase_correlate_surface(scene, model)?;
    scene.plan.recycle_real(delta);
    Ok(peak)
}

/// The `count` best translations (see [`translation_peaks`]) of a model
/// against a precomputed scene spectrum, best first.
/// Only shifts `within` the bounds (all when None) are peaks.
pub fn phase_correlate_peaks<T: FftFloat>(
    scene: &VoxelSpectrum<T>,
    model: &VoxelSpectrum<T>,
    count: usize,
    min_separation: usize,
    within: Option<&ShiftBounds>,
) -> Result<Vec<TranslationPeak>> {
    check_compatible(&scene.spec, &model.spec)?;
    let mut delta = correlation_surface(&scene.plan, &scene.spectrum, &model.spectrum)?;
    // Finite by construction (the inverse of bins of modulus 1 or 0): no
    // scan of the whole surface for NaN.
    let peaks = peaks_of_surface(&mut delta, &scene.spec, count, min_separation, within);
    scene.plan.recycle_real(delta);
    peaks
}

/// As [`phase_correlate`], also returning the correlation surface `delta`
/// (row-major `[x][y][z]`, cyclic shifts).
pub fn phase_correlate_surface<T: FftFloat>(
    scene: &VoxelSpectrum<T>,
    model: &VoxelSpectrum<T>,
) -> Result<(Vec<T>, TranslationPeak)> {
    check_compatible(&scene.spec, &model.spec)?;
    let delta = correlation_surface(&scene.plan, &scene.spectrum, &model.spectrum)?;
    let peak = translation_peak(&delta, scene.spec.shape, scene.spec.resolution)?;
    Ok((delta, peak))
}

/// Phase correlation of two voxel grids (both transformed here; prefer
/// [`VoxelSpectrum`] + [`phase_correlate`] when one grid is reused).
pub fn phase_correlation(f: &VoxelGrid, g: &VoxelGrid) -> Result<TranslationPeak> {
    check_compatible(&f.spec, &g.spec)?;
    phase_correlate(&VoxelSpectrum::<f64>::new(f)?, &VoxelSpectrum::new(g)?)
}

/// Phase correlation of raw row-major `[x][y][z]` arrays of `shape` (the
/// Python binding's entry point). Resolution is 1, so `translation` equals
/// `shift_voxels`. Returns the surface `delta` and its peak.
pub fn phase_correlation_grids(
    f: &[f64],
    g: &[f64],
    shape: [usize; 3],
) -> Result<(Vec<f64>, TranslationPeak)> {
    let spec = VoxelGridSpec::new([0.0; 3], 1.0, shape)?;
    if g.len() != f.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "second grid",
            expected: format!("{} values like the first grid", f.len()),
            got: format!("{} values", g.len()),
        });
    }
    let scene = VoxelSpectrum::<f64>::from_values(spec, f)?;
    let model = VoxelSpectrum::from_values(spec, g)?;
    phase_correlate_surface(&scene, &model)
}

fn check_compatible(a: &VoxelGridSpec, b: &VoxelGridSpec) -> Result<()> {
    let tolerance = 1e-12 * a.resolution.abs().max(b.resolution.abs());
    if a.shape != b.shape || (a.resolution - b.resolution).abs() > tolerance {
        return Err(SpectralError::ShapeMismatch {
            what: "model grid",
            expected: format!("shape {:?} at resolution {}", a.shape, a.resolution),
            got: format!("shape {:?} at resolution {}", b.shape, b.resolution),
        });
    }
    Ok(())
}

/// `delta = IFFT(F conj(G) / |F conj(G)|)`, normalised so identical inputs
/// give a peak of 1.
fn correlation_surface<T: FftFloat>(
    plan: &Fft3Plan<T>,
    f: &Spectrum3<T>,
    g: &Spectrum3<T>,
) -> Result<Vec<T>> {
    let bytes = (plan.spectrum_len() * std::mem::size_of::<Complex<T>>()
        + plan.len() * std::mem::size_of::<T>()) as u64;
    ensure_fits("phase correlation", bytes)?;
    let mut cross = plan.take_work();
    let max_sq = cross
        .par_iter_mut()
        .zip(f.data().par_iter().zip(g.data().par_iter()))
        .map(|(c, (a, b))| {
            *c = a * b.conj();
            c.norm_sqr()
        })
        .reduce(T::zero, T::max);
    // Below the type's rounding a bin's phase is noise, whatever the floor.
    let floor = T::narrow(RELATIVE_MAGNITUDE_FLOOR).max(T::epsilon());
    let floor_sq = max_sq * floor * floor;
    // A plain loop over chunks, the scale chosen without a branch: the
    // compiler vectorises the square roots and divisions (the dear part).
    cross.par_chunks_mut(NORMALISE_CHUNK).for_each(|chunk| {
        for c in chunk {
            let m = c.norm_sqr();
            let inverse = T::one() / m.sqrt();
            let scale = if m > floor_sq && m > T::zero() {
                inverse
            } else {
                T::zero()
            };
            c.re *= scale;
            c.im *= scale;
        }
    });
    plan.inverse_owned(Spectrum3::from_parts(f.shape(), cross))
}

/// Peak of a correlation surface `delta` (row-major `[x][y][z]` of `shape`,
/// cyclic shifts), refined below the voxel, with translations scaled by
/// `resolution`. Errors: wrong length, NaN/inf in `delta`, bad resolution.
pub fn translation_peak<T: FftFloat>(
    delta: &[T],
    shape: [usize; 3],
    resolution: f64,
) -> Result<TranslationPeak> {
    let spec = VoxelGridSpec::new([0.0; 3], resolution, shape)?;
    check_surface(delta, &spec)?;
    // Largest value, first index on ties (so the result is deterministic).
    let (best, delta_max) = delta
        .par_chunks(PEAK_CHUNK)
        .enumerate()
        .map(|(c, chunk)| {
            let mut best = (c * PEAK_CHUNK, chunk[0]);
            for (i, &v) in chunk.iter().enumerate() {
                if v > best.1 {
                    best = (c * PEAK_CHUNK + i, v);
                }
            }
            best
        })
        .reduce(
            || (usize::MAX, T::neg_infinity()),
            |a, b| {
                if b.1 > a.1 || (b.1 == a.1 && b.0 < a.0) {
                    b
                } else {
                    a
                }
            },
        );
    Ok(refined_peak(delta, &spec, best, delta_max.widen()))
}

/// A correlation surface must fill its grid with finite values.
fn check_surface<T: FftFloat>(delta: &[T], spec: &VoxelGridSpec) -> Result<()> {
    if delta.len() != spec.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "correlation surface",
            expected: format!("{} values for shape {:?}", spec.len(), spec.shape),
            got: format!("{} values", delta.len()),
        });
    }
    if let Some(index) = crate::fft3::first_non_finite(delta) {
        return Err(SpectralError::NonFinite {
            what: "correlation surface",
            index,
        });
    }
    Ok(())
}

/// Inclusive range of signed shifts (voxels; a cyclic index `s >= n/2` reads
/// as `s - n`) per axis.
pub type ShiftBounds = [(i64, i64); 3];

/// The `count` highest peaks of a correlation surface (see [`translation_peak`]),
/// best first, each at least `min_separation` voxels (cyclic, per axis) from
/// the ones before: in clutter the right shift is not always the highest.
/// Only shifts `within` the bounds (all when None) count. `delta` is used as
/// scratch space (cells near each peak are cleared).
/// Errors: as [`translation_peak`], and bounds that hold no cell.
pub fn translation_peaks<T: FftFloat>(
    delta: &mut [T],
    shape: [usize; 3],
    resolution: f64,
    count: usize,
    min_separation: usize,
    within: Option<&ShiftBounds>,
) -> Result<Vec<TranslationPeak>> {
    let spec = VoxelGridSpec::new([0.0; 3], resolution, shape)?;
    check_surface(delta, &spec)?;
    peaks_of_surface(delta, &spec, count, min_separation, within)
}

/// [`translation_peaks`] of a surface of `spec.len()` finite values (the
/// spec's origin plays no part: shifts are relative).
fn peaks_of_surface<T: FftFloat>(
    delta: &mut [T],
    spec: &VoxelGridSpec,
    count: usize,
    min_separation: usize,
    within: Option<&ShiftBounds>,
) -> Result<Vec<TranslationPeak>> {
    let shape = spec.shape;
    let allowed: [Vec<usize>; 3] = std::array::from_fn(|axis| {
        let n = shape[axis];
        (0..n)
            .filter(|&s| {
                within.is_none_or(|bounds| {
                    let signed = if 2 * s >= n {
                        s as i64 - n as i64
                    } else {
                        s as i64
                    };
                    (bounds[axis].0..=bounds[axis].1).contains(&signed)
                })
            })
            .collect()
    });
    if allowed.iter().any(|a| a.is_empty()) {
        return Err(SpectralError::OutOfRange {
            what: "shift bounds",
            accepted: format!("bounds that hold at least one shift of the grid {shape:?}"),
            got: format!("{within:?}"),
        });
    }
    let [_, ny, nz] = shape;
    let z_runs = runs(&allowed[2]);
    let mut peaks: Vec<TranslationPeak> = Vec::with_capacity(count);
    while peaks.len() < count {
        if let Some(last) = peaks.last() {
            clear_around(delta, spec, last.index, min_separation);
        }
        // Serial: this runs inside the per-candidate parallel loop. Largest
        // value, first index on ties (so the result is deterministic): cells
        // are visited in increasing index order and only a larger value wins.
        let mut best = (0, T::neg_infinity());
        for &x in &allowed[0] {
            for &y in &allowed[1] {
                let row = (x * ny + y) * nz;
                for z in &z_runs {
                    let cells = &delta[row + z.start..row + z.end];
                    let largest = largest_value(cells);
                    if largest > best.1 {
                        let at = cells.iter().position(|&v| v == largest).unwrap_or(0);
                        best = (row + z.start + at, largest);
                    }
                }
            }
        }
        if !best.1.is_finite() {
            break;
        }
        peaks.push(refined_peak(delta, spec, best.0, best.1.widen()));
    }
    Ok(peaks)
}

/// Increasing indices as runs of consecutive ones.
fn runs(indices: &[usize]) -> Vec<std::ops::Range<usize>> {
    let mut out: Vec<std::ops::Range<usize>> = Vec::new();
    for &i in indices {
        match out.last_mut() {
            Some(run) if run.end == i => run.end += 1,
            _ => out.push(i..i + 1),
        }
    }
    out
}

/// The largest value of `values` (-inf when empty), in lanes the compiler
/// turns into SIMD maxima: the peak search reads every cell of the surface.
fn largest_value<T: FftFloat>(values: &[T]) -> T {
    const LANES: usize = 8;
    let mut lanes = [T::neg_infinity(); LANES];
    let chunks = values.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (m, &v) in lanes.iter_mut().zip(chunk) {
            *m = if v > *m { v } else { *m };
        }
    }
    rest.iter()
        .chain(&lanes)
        .fold(T::neg_infinity(), |m, &v| if v > m { v } else { m })
}

/// Sets the cells within `radius` (cyclic, per axis) of `centre` to -inf.
fn clear_around<T: FftFloat>(
    delta: &mut [T],
    spec: &VoxelGridSpec,
    centre: [usize; 3],
    radius: usize,
) {
    let span = |axis: usize| {
        let n = spec.shape[axis];
        let r = radius.min((n - 1) / 2);
        (0..=2 * r).map(move |o| (centre[axis] + n - r + o) % n)
    };
    for x in span(0) {
        for y in span(1) {
            for z in span(2) {
                delta[spec.linear_index([x, y, z])] = T::neg_infinity();
            }
        }
    }
}

/// The peak at linear cell `best` of `delta`, refined below the voxel.
fn refined_peak<T: FftFloat>(
    delta: &[T],
    spec: &VoxelGridSpec,
    best: usize,
    delta_max: f64,
) -> TranslationPeak {
    let shape = spec.shape;
    let [_, ny, nz] = shape;
    let index = [best / (ny * nz), (best / nz) % ny, best % nz];
    let mut shift_voxels = [0.0; 3];
    let mut translation = [0.0; 3];
    for axis in 0..3 {
        let n = shape[axis];
        let s = index[axis];
        let whole = if 2 * s >= n {
            s as f64 - n as f64
        } else {
            s as f64
        };
        let at = |offset: usize| {
            let mut cell = index;
            cell[axis] = (s + offset) % n;
            // Cleared cells (earlier peaks) read as no evidence.
            delta[spec.linear_index(cell)].widen().max(0.0)
        };
        shift_voxels[axis] = whole + subvoxel_offset(delta_max, at(1), at(n - 1), n);
        translation[axis] = shift_voxels[axis] * spec.resolution;
    }
    TranslationPeak {
        shift_voxels,
        translation,
        delta_max,
        index,
    }
}

/// Foroosh et al. (2002): with the larger neighbour `side` of the peak,
/// `d = side / (side + peak)`, signed toward that neighbour; 0 when the
/// neighbour is not positive or the axis is too short to have two neighbours.
fn subvoxel_offset(peak: f64, next: f64, prev: f64, n: usize) -> f64 {
    if n < 3 {
        return 0.0;
    }
    let (side, sign) = if next >= prev {
        (next, 1.0)
    } else {
        (prev, -1.0)
    };
    if side <= 0.0 || side + peak <= 0.0 {
        return 0.0;
    }
    sign * side / (side + peak)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn translation_peaks_are_best_first_and_apart() {
        let shape = [8, 8, 8];
        let spec = VoxelGridSpec::new([0.0; 3], 0.5, shape).unwrap();
        let mut delta = vec![0.0; spec.len()];
        delta[spec.linear_index([1, 2, 3])] = 0.9;
        delta[spec.linear_index([1, 2, 4])] = 0.8; // beside the first: suppressed
        delta[spec.linear_index([6, 5, 0])] = 0.7; // wraps to a shift of (-2, -3, 0)
        let peaks = translation_peaks(&mut delta, shape, 0.5, 3, 1, None).unwrap();
        assert_eq!(peaks.len(), 3);
        assert_eq!(peaks[0].index, [1, 2, 3]);
        assert_eq!(peaks[1].index, [6, 5, 0]);
        assert_eq!(peaks[1].delta_max, 0.7);
        assert_eq!(peaks[1].shift_voxels, [-2.0, -3.0, 0.0]);
        assert!(peaks[2].delta_max <= 0.7);
    }

    #[test]
    fn the_peak_search_finds_the_first_largest_cell_within_wrapped_bounds() {
        // Rows of 13 (not a multiple of the SIMD lanes), values on a coarse
        // lattice so that ties are common, bounds that wrap past zero.
        let shape = [5, 4, 13];
        let spec = VoxelGridSpec::new([0.0; 3], 1.0, shape).unwrap();
        let bounds = [(-2, 1), (-1, 1), (-4, 3)];
        let signed = |s: usize, n: usize| {
            if 2 * s >= n {
                s as i64 - n as i64
            } else {
                s as i64
            }
        };
        for seed in 0..20u64 {
            let delta: Vec<f32> = (0..spec.len() as u64)
                .map(|i| ((i * 2654435761 + seed * 40503) % 7) as f32 / 7.0)
                .collect();
            let mut best = (usize::MAX, f32::NEG_INFINITY);
            for (i, &v) in delta.iter().enumerate() {
                let cell = [i / 52, (i / 13) % 4, i % 13];
                let inside = (0..3)
                    .all(|a| (bounds[a].0..=bounds[a].1).contains(&signed(cell[a], shape[a])));
                if inside && v > best.1 {
                    best = (i, v);
                }
            }
            let mut surface = delta.clone();
            let peak = translation_peaks(&mut surface, shape, 1.0, 1, 1, Some(&bounds)).unwrap()[0];
            assert_eq!(spec.linear_index(peak.index), best.0, "seed {seed}");
            assert_eq!(peak.delta_max, f64::from(best.1));
        }
    }

    #[test]
    fn translation_peaks_keep_within_their_bounds() {
        let shape = [8, 8, 8];
        let spec = VoxelGridSpec::new([0.0; 3], 0.5, shape).unwrap();
        let mut delta = vec![0.0; spec.len()];
        delta[spec.linear_index([1, 2, 3])] = 0.9; // shift (1, 2, 3): x out of bounds
        delta[spec.linear_index([6, 5, 0])] = 0.7; // shift (-2, -3, 0): inside
        let bounds = [(-3, 0), (-4, 3), (0, 3)];
        let peaks = translation_peaks(&mut delta, shape, 0.5, 2, 1, Some(&bounds)).unwrap();
        assert_eq!(peaks[0].index, [6, 5, 0]);
        for p in &peaks {
            for (axis, &(lo, hi)) in bounds.iter().enumerate() {
                let s = p.index[axis] as i64;
                let signed = if 2 * s >= 8 { s - 8 } else { s };
                assert!((lo..=hi).contains(&signed), "{p:?}");
            }
        }
        let nowhere = [(5, 6), (0, 0), (0, 0)];
        let mut delta = vec![0.0; spec.len()];
        assert!(translation_peaks(&mut delta, shape, 0.5, 1, 1, Some(&nowhere)).is_err());
    }

    #[test]
    fn subvoxel_offset_is_exact_for_sinc() {
        let sinc = |x: f64| {
            if x == 0.0 {
                1.0
            } else {
                (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
            }
        };
        for d in [0.1, 0.3, 0.45] {
            let got = subvoxel_offset(sinc(d), sinc(1.0 - d), sinc(-1.0 - d), 16);
            assert!((got - d).abs() < 1e-12);
            let got = subvoxel_offset(sinc(d), sinc(-1.0 - d), sinc(1.0 - d), 16);
            assert!((got + d).abs() < 1e-12);
        }
        assert_eq!(subvoxel_offset(1.0, -0.1, -0.2, 16), 0.0);
        assert_eq!(subvoxel_offset(1.0, 0.5, 0.5, 2), 0.0);
    }

    #[test]
    fn peak_wraps_negative_shifts() {
        let shape = [4, 5, 6];
        let mut delta = vec![0.0; 120];
        delta[(3 * 5 + 2) * 6 + 3] = 1.0;
        let peak = translation_peak(&delta, shape, 0.5).unwrap();
        assert_eq!(peak.index, [3, 2, 3]);
        assert_eq!(peak.shift_voxels, [-1.0, 2.0, -3.0]);
        assert_eq!(peak.translation, [-0.5, 1.0, -1.5]);
        assert_eq!(peak.delta_max, 1.0);
        assert!(translation_peak(&delta[1..], shape, 1.0).is_err());
    }
}

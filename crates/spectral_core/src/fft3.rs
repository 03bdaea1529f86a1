//! Real-to-complex 3-D FFT over row-major `[nx][ny][nz]` grids (z fastest),
//! the work horse of the R^3 phase correlation, in f64 or f32 ([`FftFloat`]).
//!
//! The forward transform runs per x-slab: real-to-complex rows along z
//! (`realfft`), a slab transpose to `[kz][y]`, complex rows along y
//! (`rustfft`). A cache-blocked global transpose then makes x contiguous and
//! complex rows along x finish the job. Slabs and column blocks are spread
//! over the rayon pool; scratch buffers live per rayon task, never per row.
//!
//! Sign and scale: the forward transform is `F(k) = sum_x f(x) e^{-2 pi i k.x/N}`
//! (unnormalised), the inverse is `f(x) = (1/N) sum_k F(k) e^{+2 pi i k.x/N}`
//! (normalised by `1/(nx ny nz)`), so `inverse(forward(f)) == f`.

use std::collections::HashMap;
use std::fmt;
use std::sync::{Arc, Mutex, OnceLock};

use num_complex::Complex;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_traits::{Float, Zero};
use rustfft::{Fft, FftPlanner};

use crate::error::{Result, SpectralError};
use crate::memory::ensure_fits;

/// Columns of the `[x][column]` work array transposed together: 16 complex
/// values are four cache lines per x, and a block of 16 rows of length nx stays
/// in L1/L2 while its x-FFTs run.
const COL_BLOCK: usize = 16;

/// x-slabs gathered together in the inverse: 4 complex values are one cache
/// line of each x-row of the spectrum.
const SLAB_BLOCK: usize = 4;

/// Plans kept by [`Fft3Plan::cached`]; older ones are dropped beyond this.
const CACHE_CAPACITY: usize = 16;

/// Buffers of each kind a plan keeps for reuse.
const POOL_CAPACITY: usize = 4;

/// The real types the transforms run in: f64 where the numbers are the
/// result, f32 where a search only needs the peak (half the memory traffic
/// and twice the SIMD lanes of f64).
pub trait FftFloat: rustfft::FftNum + Float + Default + std::ops::MulAssign {
    /// The process-wide cache of [`Fft3Plan::cached`] for this type.
    fn plan_cache() -> &'static PlanCache<Self>;
    /// `v` rounded to this type.
    fn narrow(v: f64) -> Self;
    /// `self` as f64 (exact).
    fn widen(self) -> f64;
}

/// Shared plans by shape.
pub type PlanCache<T> = Mutex<HashMap<[usize; 3], Arc<Fft3Plan<T>>>>;

impl FftFloat for f64 {
    fn plan_cache() -> &'static PlanCache<Self> {
        static CACHE: OnceLock<PlanCache<f64>> = OnceLock::new();
        CACHE.get_or_init(|| Mutex::new(HashMap::new()))
    }
    fn narrow(v: f64) -> Self {
        v
    }
    fn widen(self) -> f64 {
        self
    }
}

impl FftFloat for f32 {
    fn plan_cache() -> &'static PlanCache<Self> {
        static CACHE: OnceLock<PlanCache<f32>> = OnceLock::new();
        CACHE.get_or_init(|| Mutex::new(HashMap::new()))
    }
    fn narrow(v: f64) -> Self {
        v as f32
    }
    fn widen(self) -> f64 {
        f64::from(self)
    }
}

fn zero<T: FftFloat>() -> Complex<T> {
    Complex::zero()
}

/// The half spectrum of a real `[nx][ny][nz]` grid.
///
/// Layout: `data[(kz * ny + ky) * nx + kx]` with `kz` in `0..nz/2 + 1`,
/// `ky` in `0..ny`, `kx` in `0..nx` (kx fastest). Bins with `kz > nz/2` are
/// the conjugates of stored ones and are not kept. Elementwise operations
/// between two spectra of the same shape need nothing more than this.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectrum3<T: FftFloat = f64> {
    shape: [usize; 3],
    data: Vec<Complex<T>>,
}

impl<T: FftFloat> Spectrum3<T> {
    /// Real-space shape `[nx, ny, nz]` of the grid this spectrum belongs to.
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }

    /// Number of stored `kz` planes, `nz/2 + 1`.
    pub fn half_len_z(&self) -> usize {
        self.shape[2] / 2 + 1
    }

    /// The stored bins in the layout documented on the type.
    pub fn data(&self) -> &[Complex<T>] {
        &self.data
    }

    /// Mutable access for elementwise operations (products, filters).
    pub fn data_mut(&mut self) -> &mut [Complex<T>] {
        &mut self.data
    }

    /// Position of bin `(kx, ky, kz)` in [`Spectrum3::data`], or `None` when
    /// it is outside the stored half spectrum.
    pub fn index_of(&self, kx: usize, ky: usize, kz: usize) -> Option<usize> {
        let [nx, ny, _] = self.shape;
        (kx < nx && ky < ny && kz < self.half_len_z()).then(|| (kz * ny + ky) * nx + kx)
    }

    /// Assembles a spectrum from its buffer (crate-internal: callers
    /// guarantee the layout and length).
    pub(crate) fn from_parts(shape: [usize; 3], data: Vec<Complex<T>>) -> Self {
        Self { shape, data }
    }

    /// The owned buffer, for handing it back to a plan's pool.
    pub(crate) fn data_vec_mut(&mut self) -> &mut Vec<Complex<T>> {
        &mut self.data
    }

    /// Bin `(kx, ky, kz)`, or `None` when it is not stored.
    pub fn get(&self, kx: usize, ky: usize, kz: usize) -> Option<Complex<T>> {
        self.index_of(kx, ky, kz).map(|i| self.data[i])
    }
}

/// FFT plans for one 3-D shape, built once and reused: planning is far more
/// expensive than a transform of a small grid, and the pose search runs
/// hundreds of transforms of one shape.
pub struct Fft3Plan<T: FftFloat = f64> {
    shape: [usize; 3],
    r2c: Arc<dyn RealToComplex<T>>,
    c2r: Arc<dyn ComplexToReal<T>>,
    fy: Arc<dyn Fft<T>>,
    iy: Arc<dyn Fft<T>>,
    fx: Arc<dyn Fft<T>>,
    ix: Arc<dyn Fft<T>>,
    /// Buffers of `spectrum_len()` bins kept between calls: faulting in
    /// fresh pages of a large allocation costs more than a transform pass.
    pool: Mutex<Vec<Vec<Complex<T>>>>,
    /// Real buffers of `len()` samples, for the same reason.
    real_pool: Mutex<Vec<Vec<T>>>,
}

impl<T: FftFloat> fmt::Debug for Fft3Plan<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fft3Plan")
            .field("shape", &self.shape)
            .finish()
    }
}

/// Per-task buffers of the slab passes (z and y transforms).
struct SlabScratch<T: FftFloat> {
    real_row: Vec<T>,
    half_row: Vec<Complex<T>>,
    real_scratch: Vec<Complex<T>>,
    complex_scratch: Vec<Complex<T>>,
    slabs: Vec<Complex<T>>,
}

impl<T: FftFloat> Fft3Plan<T> {
    /// Plans the transforms of a `[nx, ny, nz]` grid. Every extent must be at
    /// least 1; the working memory of one transform must fit (else `TooLarge`).
    pub fn new(shape: [usize; 3]) -> Result<Self> {
        Self::check_shape(shape)?;
        let [nx, ny, nz] = shape;
        let mut real_planner = RealFftPlanner::<T>::new();
        let mut planner = FftPlanner::<T>::new();
        Ok(Self {
            shape,
            r2c: real_planner.plan_fft_forward(nz),
            c2r: real_planner.plan_fft_inverse(nz),
            fy: planner.plan_fft_forward(ny),
            iy: planner.plan_fft_inverse(ny),
            fx: planner.plan_fft_forward(nx),
            ix: planner.plan_fft_inverse(nx),
            pool: Mutex::new(Vec::new()),
            real_pool: Mutex::new(Vec::new()),
        })
    }

    /// A shared plan for `shape` from a small process-wide cache, so callers
    /// that transform many grids of one shape plan only once.
    pub fn cached(shape: [usize; 3]) -> Result<Arc<Self>> {
        let cache = T::plan_cache();
        // A poisoned lock only means another thread panicked mid-insert; the
        // map itself is still valid.
        let mut map = cache.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(plan) = map.get(&shape) {
            return Ok(Arc::clone(plan));
        }
        let plan = Arc::new(Self::new(shape)?);
        if map.len() >= CACHE_CAPACITY {
            map.clear();
        }
        map.insert(shape, Arc::clone(&plan));
        Ok(plan)
    }

    /// Real-space shape `[nx, ny, nz]` this plan transforms.
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }

    /// Number of real samples, `nx * ny * nz`.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Always false: a plan has at least one sample per axis.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of complex bins of the half spectrum, `nx * ny * (nz/2 + 1)`.
    pub fn spectrum_len(&self) -> usize {
        self.shape[0] * self.shape[1] * (self.shape[2] / 2 + 1)
    }

    /// Validates extents and the memory one transform needs (two half spectra).
    fn check_shape(shape: [usize; 3]) -> Result<()> {
        if let Some(axis) = shape.iter().position(|&n| n == 0) {
            return Err(SpectralError::OutOfRange {
                what: "FFT grid extent",
                accepted: "at least 1 along every axis".into(),
                got: format!("{shape:?} (axis {axis} is 0)"),
            });
        }
        let bins = shape[0]
            .checked_mul(shape[1])
            .and_then(|v| v.checked_mul(shape[2] / 2 + 1));
        let bytes = bins
            .and_then(|b| b.checked_mul(2 * std::mem::size_of::<Complex<T>>()))
            .map_or(u64::MAX, |b| b as u64);
        ensure_fits("3-D FFT working memory", bytes)
    }

    /// A buffer of `spectrum_len()` bins from the pool; its contents are
    /// arbitrary, callers overwrite every bin.
    pub(crate) fn take_work(&self) -> Vec<Complex<T>> {
        let pooled = self.pool.lock().unwrap_or_else(|e| e.into_inner()).pop();
        pooled.unwrap_or_else(|| zeroed(self.spectrum_len(), zero()))
    }

    /// Returns a buffer to the pool (a few are kept, the rest freed).
    fn recycle(&self, work: Vec<Complex<T>>) {
        if work.len() != self.spectrum_len() {
            return;
        }
        let mut pool = self.pool.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() < POOL_CAPACITY {
            pool.push(work);
        }
    }

    /// A real buffer of `len()` samples from the pool (contents arbitrary).
    fn take_real(&self) -> Vec<T> {
        let pooled = self
            .real_pool
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .pop();
        pooled.unwrap_or_else(|| zeroed(self.len(), T::zero()))
    }

    /// Hands a real grid of this plan's shape (e.g. a spent correlation
    /// surface) back for reuse as the output of a later [`Fft3Plan::inverse`].
    pub fn recycle_real(&self, values: Vec<T>) {
        if values.len() != self.len() {
            return;
        }
        let mut pool = self.real_pool.lock().unwrap_or_else(|e| e.into_inner());
        if pool.len() < POOL_CAPACITY {
            pool.push(values);
        }
    }

    /// Minimum items per rayon task so that each thread gets a few tasks:
    /// per-task scratch is then allocated a handful of times per call.
    fn min_task_len(items: usize) -> usize {
        (items / (4 * rayon::current_num_threads())).max(1)
    }

    fn slab_scratch(&self) -> SlabScratch<T> {
        let nz = self.shape[2];
        let nzc = nz / 2 + 1;
        let real_scratch = self.r2c.get_scratch_len().max(self.c2r.get_scratch_len());
        let complex_scratch = self
            .fy
            .get_inplace_scratch_len()
            .max(self.iy.get_inplace_scratch_len());
        SlabScratch {
            real_row: vec![T::zero(); nz],
            half_row: vec![zero(); nzc],
            real_scratch: vec![zero(); real_scratch],
            complex_scratch: vec![zero(); complex_scratch],
            slabs: Vec::new(),
        }
    }

    /// Forward transform of row-major `[nx][ny][nz]` real data (unnormalised).
    /// Errors: wrong length (`ShapeMismatch`), NaN/inf (`NonFinite`),
    /// insufficient memory (`TooLarge`).
    pub fn forward(&self, input: &[f64]) -> Result<Spectrum3<T>> {
        let [nx, ny, nz] = self.shape;
        if input.len() != self.len() {
            return Err(SpectralError::ShapeMismatch {
                what: "FFT input",
                expected: format!("{} values ({nx}x{ny}x{nz})", self.len()),
                got: format!("{} values", input.len()),
            });
        }
        if let Some(index) = first_non_finite(input) {
            return Err(SpectralError::NonFinite {
                what: "FFT input",
                index,
            });
        }
        Self::check_shape(self.shape)?;
        let slab_len = ny * nz;
        Ok(self.forward_slabs(|x, s, out| {
            let slab = &input[x * slab_len..(x + 1) * slab_len];
            // A rotated model fills a few slabs and rows of a scene-sized
            // grid; the transform of zeros is zero, so those are skipped.
            if slab.iter().all(|&v| v == 0.0) {
                return false;
            }
            for (y, row) in slab.chunks_exact(nz).enumerate() {
                if row.iter().all(|&v| v == 0.0) {
                    continue;
                }
                for (to, &from) in s.real_row.iter_mut().zip(row) {
                    *to = T::narrow(from);
                }
                self.row_forward(s, y, out);
            }
            true
        }))
    }

    /// The forward transform of a grid that is 1 in the cells at the sorted,
    /// distinct linear indices `ones` (row-major `[x][y][z]`) and 0 elsewhere:
    /// the same bins as [`Fft3Plan::forward`] of that grid, without reading
    /// (or allocating) the dense grid. A voxelised model fills a few hundred
    /// of the scene grid's million cells.
    /// Errors: indices unsorted, repeated or out of range (`OutOfRange`),
    /// insufficient memory (`TooLarge`).
    pub fn forward_ones(&self, ones: &[usize]) -> Result<Spectrum3<T>> {
        let [_, ny, nz] = self.shape;
        if let Some(at) = (1..ones.len()).find(|&i| ones[i] <= ones[i - 1]) {
            return Err(SpectralError::OutOfRange {
                what: "occupied cells",
                accepted: "strictly increasing linear indices".into(),
                got: format!("index {} after {} (position {at})", ones[at], ones[at - 1]),
            });
        }
        if let Some(&last) = ones.last().filter(|&&i| i >= self.len()) {
            return Err(SpectralError::OutOfRange {
                what: "occupied cells",
                accepted: format!(
                    "linear indices below {} (grid {:?})",
                    self.len(),
                    self.shape
                ),
                got: last.to_string(),
            });
        }
        Self::check_shape(self.shape)?;
        let slab_len = ny * nz;
        Ok(self.forward_slabs(|x, s, out| {
            let first = ones.partition_point(|&i| i < x * slab_len);
            let last = ones.partition_point(|&i| i < (x + 1) * slab_len);
            let mut cells = ones[first..last]
                .iter()
                .map(|&i| i - x * slab_len)
                .peekable();
            if cells.peek().is_none() {
                return false;
            }
            while let Some(&cell) = cells.peek() {
                let y = cell / nz;
                s.real_row.fill(T::zero());
                while let Some(z) = cells.next_if(|&c| c / nz == y).map(|c| c % nz) {
                    s.real_row[z] = T::one();
                }
                self.row_forward(s, y, out);
            }
            true
        }))
    }

    /// Transforms `s.real_row` along z into row `y` of a slab's `[kz][y]` columns.
    fn row_forward(&self, s: &mut SlabScratch<T>, y: usize, out: &mut [Complex<T>]) {
        let ny = self.shape[1];
        self.r2c
            .process_with_scratch(&mut s.real_row, &mut s.half_row, &mut s.real_scratch)
            .expect("row lengths are set by the plan");
        for (kz, v) in s.half_row.iter().enumerate() {
            out[kz * ny + y] = *v;
        }
    }

    /// The forward transform's two passes; `fill(x, scratch, slab)` puts the
    /// z-transforms of x-slab `x`'s non-zero rows into `slab` (zeroed before)
    /// through [`Self::row_forward`], and says whether it had any.
    fn forward_slabs<F>(&self, fill: F) -> Spectrum3<T>
    where
        F: Fn(usize, &mut SlabScratch<T>, &mut [Complex<T>]) -> bool + Sync,
    {
        let [nx, ny, nz] = self.shape;
        let ncols = (nz / 2 + 1) * ny;

        // Pass 1, per x-slab: z (real-to-complex), transpose to [kz][y], y.
        let mut work = self.take_work();
        work.par_chunks_mut(ncols)
            .enumerate()
            .with_min_len(Self::min_task_len(nx))
            .for_each_init(
                || self.slab_scratch(),
                |s, (x, out)| {
                    out.fill(zero());
                    if fill(x, s, out) {
                        self.fy.process_with_scratch(out, &mut s.complex_scratch);
                    }
                },
            );

        // Pass 2, per block of columns: transpose [x][col] -> [col][x], then x.
        let mut data = self.take_work();
        let work_ref = &work;
        let blocks = ncols.div_ceil(COL_BLOCK);
        data.par_chunks_mut(COL_BLOCK * nx)
            .enumerate()
            .with_min_len(Self::min_task_len(blocks))
            .for_each_init(
                || vec![zero(); self.fx.get_inplace_scratch_len()],
                |scratch, (block, chunk)| {
                    let c0 = block * COL_BLOCK;
                    let width = chunk.len() / nx;
                    for x in 0..nx {
                        let src = &work_ref[x * ncols + c0..x * ncols + c0 + width];
                        for (j, v) in src.iter().enumerate() {
                            chunk[j * nx + x] = *v;
                        }
                    }
                    self.fx.process_with_scratch(chunk, scratch);
                },
            );
        self.recycle(work);
        Spectrum3 {
            shape: self.shape,
            data,
        }
    }

    /// Inverse transform, normalised by `1/(nx ny nz)` so that
    /// `inverse(&forward(f)?)? == f`. Returns row-major `[nx][ny][nz]` data.
    /// The imaginary parts that a real signal's spectrum cannot have (on the
    /// `kz = 0` and `kz = nz/2` planes) are ignored, i.e. the real part of the
    /// full inverse is returned.
    pub fn inverse(&self, spectrum: &Spectrum3<T>) -> Result<Vec<T>> {
        self.check_spectrum(spectrum)?;
        // Copy into a pooled buffer rather than a fresh clone (page faults).
        let mut data = self.take_work();
        data.par_iter_mut()
            .zip(spectrum.data.par_iter())
            .for_each(|(d, s)| *d = *s);
        self.inverse_owned(Spectrum3::from_parts(self.shape, data))
    }

    /// As [`Fft3Plan::inverse`] but consumes the spectrum and uses its buffer
    /// as working memory, saving one copy (the phase correlation's path).
    pub fn inverse_owned(&self, spectrum: Spectrum3<T>) -> Result<Vec<T>> {
        self.check_spectrum(&spectrum)?;
        Self::check_shape(self.shape)?;
        let [nx, ny, nz] = self.shape;
        let nzc = nz / 2 + 1;
        let ncols = nzc * ny;
        let scale = T::one() / T::narrow(self.len() as f64);
        let mut data = spectrum.data;
        debug_assert_eq!(data.len(), ncols * nx);

        // Pass 1: x rows are contiguous; transform them in place.
        let blocks = ncols.div_ceil(COL_BLOCK);
        data.par_chunks_mut(COL_BLOCK * nx)
            .with_min_len(Self::min_task_len(blocks))
            .for_each_init(
                || vec![zero(); self.ix.get_inplace_scratch_len()],
                |scratch, chunk| self.ix.process_with_scratch(chunk, scratch),
            );

        // Pass 2, per block of x-slabs: gather [col][x] -> [x][col], then y
        // and z (complex-to-real) per slab.
        let data_ref = &data;
        let mut out = self.take_real();
        out.par_chunks_mut(SLAB_BLOCK * ny * nz)
            .enumerate()
            .with_min_len(Self::min_task_len(nx.div_ceil(SLAB_BLOCK)))
            .for_each_init(
                || self.slab_scratch(),
                |s, (block, chunk)| {
                    let x0 = block * SLAB_BLOCK;
                    let nslab = chunk.len() / (ny * nz);
                    s.slabs.resize(nslab * ncols, zero());
                    for c in 0..ncols {
                        let src = &data_ref[c * nx + x0..c * nx + x0 + nslab];
                        for (j, v) in src.iter().enumerate() {
                            s.slabs[j * ncols + c] = *v;
                        }
                    }
                    for (slab, out_slab) in s
                        .slabs
                        .chunks_exact_mut(ncols)
                        .zip(chunk.chunks_exact_mut(ny * nz))
                    {
                        self.iy.process_with_scratch(slab, &mut s.complex_scratch);
                        for (y, row) in out_slab.chunks_exact_mut(nz).enumerate() {
                            for (kz, v) in s.half_row.iter_mut().enumerate() {
                                *v = slab[kz * ny + y];
                            }
                            // A real row's DC (and Nyquist) bin is real; drop
                            // the rounding residue that realfft would reject.
                            s.half_row[0].im = T::zero();
                            if nz % 2 == 0 {
                                s.half_row[nzc - 1].im = T::zero();
                            }
                            self.c2r
                                .process_with_scratch(&mut s.half_row, row, &mut s.real_scratch)
                                .expect("row lengths are set by the plan");
                            row.iter_mut().for_each(|v| *v *= scale);
                        }
                    }
                },
            );
        self.recycle(data);
        Ok(out)
    }

    /// Hands a spent spectrum's buffer to the plan for reuse as work memory.
    pub fn recycle_spectrum(&self, spectrum: Spectrum3<T>) {
        if spectrum.shape == self.shape && spectrum.data.len() == self.spectrum_len() {
            self.recycle(spectrum.data);
        }
    }

    fn check_spectrum(&self, spectrum: &Spectrum3<T>) -> Result<()> {
        if spectrum.shape != self.shape || spectrum.data.len() != self.spectrum_len() {
            return Err(SpectralError::ShapeMismatch {
                what: "spectrum",
                expected: format!("shape {:?}", self.shape),
                got: format!("shape {:?}", spectrum.shape),
            });
        }
        Ok(())
    }
}

/// Index of the first NaN/inf value. Scans blocks in parallel with a
/// vectorisable test per block; only a failing block is searched elementwise.
pub(crate) fn first_non_finite<T: Float + Send + Sync>(values: &[T]) -> Option<usize> {
    const BLOCK: usize = 1 << 12;
    values
        .par_chunks(BLOCK)
        .position_first(|chunk| !chunk.iter().fold(true, |ok, v| ok & v.is_finite()))
        .and_then(|b| {
            let start = b * BLOCK;
            values[start..]
                .iter()
                .position(|v| !v.is_finite())
                .map(|i| start + i)
        })
}

/// A new buffer filled in parallel, so that its page faults are shared among
/// the threads.
fn zeroed<T: Copy + Send + Sync>(len: usize, value: T) -> Vec<T> {
    rayon::iter::repeat_n(value, len).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    const ZERO: Complex64 = Complex64::new(0.0, 0.0);
    use std::f64::consts::PI;

    fn pseudo_random(n: usize, seed: u64) -> Vec<f64> {
        // Small LCG: enough variety for transform tests, no dev-dependency.
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect()
    }

    fn direct_dft(input: &[f64], [nx, ny, nz]: [usize; 3], k: [usize; 3]) -> Complex64 {
        let mut sum = ZERO;
        for x in 0..nx {
            for y in 0..ny {
                for z in 0..nz {
                    let phase = -2.0
                        * PI
                        * ((k[0] * x) as f64 / nx as f64
                            + (k[1] * y) as f64 / ny as f64
                            + (k[2] * z) as f64 / nz as f64);
                    sum += Complex64::from_polar(input[(x * ny + y) * nz + z], phase);
                }
            }
        }
        sum
    }

    #[test]
    fn matches_direct_dft_and_round_trips() {
        for shape in [
            [4, 6, 5],
            [3, 4, 8],
            [1, 1, 1],
            [5, 1, 2],
            [2, 3, 1],
            [9, 7, 3],
        ] {
            let plan = Fft3Plan::<f64>::new(shape).unwrap();
            let input = pseudo_random(plan.len(), 7);
            let spectrum = plan.forward(&input).unwrap();
            for kz in 0..shape[2] / 2 + 1 {
                for ky in 0..shape[1] {
                    for kx in 0..shape[0] {
                        let want = direct_dft(&input, shape, [kx, ky, kz]);
                        let got = spectrum.get(kx, ky, kz).unwrap();
                        assert!((want - got).norm() < 1e-10, "{shape:?} {kx},{ky},{kz}");
                    }
                }
            }
            let back = plan.inverse(&spectrum).unwrap();
            for (a, b) in input.iter().zip(&back) {
                assert!((a - b).abs() < 1e-12, "{shape:?}");
            }
        }
    }

    /// Single precision gives the same transform to its rounding.
    #[test]
    fn single_precision_agrees_with_double() {
        let shape = [9, 12, 10];
        let input = pseudo_random(shape.iter().product(), 3);
        let double = Fft3Plan::<f64>::new(shape).unwrap();
        let single = Fft3Plan::<f32>::new(shape).unwrap();
        let (a, b) = (
            double.forward(&input).unwrap(),
            single.forward(&input).unwrap(),
        );
        let largest = a.data().iter().map(|v| v.norm()).fold(0.0, f64::max);
        for (x, y) in a.data().iter().zip(b.data()) {
            let y = Complex64::new(y.re.widen(), y.im.widen());
            assert!((x - y).norm() < 1e-5 * largest, "{x} against {y}");
        }
        let back = single.inverse(&b).unwrap();
        for (x, y) in input.iter().zip(&back) {
            assert!((x - y.widen()).abs() < 1e-5, "{x} against {y}");
        }
    }

    /// Zero slabs and rows take a short cut; the spectrum is still the DFT.
    #[test]
    fn sparse_grids_match_the_direct_dft() {
        let shape = [6, 5, 8];
        let plan = Fft3Plan::<f64>::new(shape).unwrap();
        let mut input = pseudo_random(plan.len(), 11);
        for (i, v) in input.iter_mut().enumerate() {
            let (x, y) = (i / (5 * 8), (i / 8) % 5);
            if x != 2 && x != 3 || y == 1 || (x == 3 && y > 2) {
                *v = 0.0;
            }
        }
        // Fill the pool with a spent buffer, so that skipped bins must be cleared.
        plan.recycle(vec![Complex64::new(1.0, 1.0); plan.spectrum_len()]);
        let spectrum = plan.forward(&input).unwrap();
        for kz in 0..shape[2] / 2 + 1 {
            for ky in 0..shape[1] {
                for kx in 0..shape[0] {
                    let want = direct_dft(&input, shape, [kx, ky, kz]);
                    let got = spectrum.get(kx, ky, kz).unwrap();
                    assert!((want - got).norm() < 1e-10, "{kx},{ky},{kz}");
                }
            }
        }
    }

    #[test]
    fn transforms_of_unit_cells_equal_those_of_the_dense_grid() {
        let shape = [6, 5, 8];
        let plan = Fft3Plan::<f32>::new(shape).unwrap();
        // Whole slabs and rows empty, several cells in one row, the last cell.
        let ones = [41, 44, 47, 52, 90, 91, 126, 200, 239];
        let mut dense = vec![0.0; plan.len()];
        for &i in &ones {
            dense[i] = 1.0;
        }
        plan.recycle(vec![Complex::new(1.0, 1.0); plan.spectrum_len()]);
        let sparse = plan.forward_ones(&ones).unwrap();
        assert_eq!(sparse, plan.forward(&dense).unwrap());
        assert_eq!(
            plan.forward_ones(&[]).unwrap(),
            plan.forward(&vec![0.0; plan.len()]).unwrap()
        );
        assert!(plan.forward_ones(&[3, 3]).is_err());
        assert!(plan.forward_ones(&[5, 2]).is_err());
        assert!(plan.forward_ones(&[240]).is_err());
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            Fft3Plan::<f64>::new([0, 4, 4]),
            Err(SpectralError::OutOfRange { .. })
        ));
        assert!(matches!(
            Fft3Plan::<f64>::new([1 << 21, 1 << 21, 1 << 21]),
            Err(SpectralError::TooLarge { .. })
        ));
        let plan = Fft3Plan::<f64>::new([2, 2, 2]).unwrap();
        assert!(matches!(
            plan.forward(&[0.0; 7]),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        let mut bad = [0.0; 8];
        bad[5] = f64::NAN;
        assert_eq!(
            plan.forward(&bad),
            Err(SpectralError::NonFinite {
                what: "FFT input",
                index: 5
            })
        );
        let other = Fft3Plan::<f64>::new([2, 2, 4]).unwrap();
        let spectrum = other.forward(&[0.0; 16]).unwrap();
        assert!(matches!(
            plan.inverse(&spectrum),
            Err(SpectralError::ShapeMismatch { .. })
        ));
    }

    #[test]
    fn cached_plans_are_shared() {
        let a = Fft3Plan::<f64>::cached([4, 4, 4]).unwrap();
        let b = Fft3Plan::<f64>::cached([4, 4, 4]).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
    }
}

//! The translation search of the pose estimator (eqs. cross_power_spectrum and
//! optimal_transform of the paper): for each rotation candidate, the voxel
//! grid of the rotated model is phase-correlated with the scene's grid, whose
//! spectrum is computed once. Candidates are independent, so they run in
//! parallel; each yields its best translations and their peak heights delta_max
//! (in clutter the right translation of a right rotation is not always the
//! highest peak, so more than one may be kept).

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::euler::Matrix3;
use crate::phase_correlation::{phase_correlate_peaks, ShiftBounds, VoxelSpectrum};
use crate::voxel::{occupied_cells, VoxelGridSpec};

/// A model's centre (of its bounding box) may lie this many model radii
/// outside the scene's bounding box: a partly scanned object's centre can lie
/// past its scanned points (the far side of an object at the edge of the heap). Half a radius
/// made the grid smaller and the search faster, but lost one-view scans
/// (benches/pose_accuracy.py, 10 heaps per set, one view: 68.9% found
/// against 73.1%, absent objects 85% against 95%).
pub const CENTRE_OUTSIDE: f64 = 1.0;

/// The scene's grid and spectrum, ready for many rotated models. The
/// transforms run in f32: a search needs the peak's place and height, which
/// single precision keeps (it rounds a bin's phase by about 1e-7 radians),
/// at half the memory traffic of f64 and twice its SIMD lanes.
#[derive(Debug)]
pub struct TranslationSearch {
    scene: VoxelSpectrum<f32>,
    spec: VoxelGridSpec,
    /// The shifts that put the model's centre within reach of the scene.
    bounds: ShiftBounds,
}

/// One rotation candidate with the translation phase correlation found for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedCandidate {
    /// Index of the rotation in the list given to [`TranslationSearch::place`].
    pub rotation_index: usize,
    /// `t` of `T_scene_model = [R | t]` (metres).
    pub translation: [f64; 3],
    /// Height of the correlation peak (eq. optimal_transform ranks by it).
    pub delta_max: f64,
}

impl TranslationSearch {
    /// Grids the scene at `resolution` metres for a model of bounding radius
    /// `model_radius` (metres, about the centre of its bounding box). Only
    /// placements whose centre lies within [`CENTRE_OUTSIDE`] radii of the scene's bounding
    /// box are searched. The FFT makes the correlation cyclic; for those
    /// placements no wrapped part of the model reaches the scene when the grid
    /// spans the box plus the radius plus that reach, half of it on each side.
    pub fn new(scene_points: &[[f64; 3]], resolution: f64, model_radius: f64) -> Result<Self> {
        if !(model_radius.is_finite() && model_radius >= 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "model radius",
                accepted: "a finite length >= 0 (metres)".into(),
                got: model_radius.to_string(),
            });
        }
        let outside = CENTRE_OUTSIDE * model_radius;
        let padding = ((model_radius + outside) / (2.0 * resolution)).ceil() as usize + 1;
        let box_spec = VoxelGridSpec::covering(scene_points, resolution, padding)?;
        // The model itself must fit the grid, however small the scene.
        let least = (2.0 * model_radius / resolution).ceil() as usize + 2;
        let spec = VoxelGridSpec::new(
            box_spec.origin,
            resolution,
            box_spec.shape.map(|n| n.max(least)),
        )?
        .fft_friendly()?;
        let scene = VoxelSpectrum::from_ones(spec, &occupied_cells(scene_points, &spec)?)?;
        let (lo, hi) = bounding_box(scene_points);
        let bounds = std::array::from_fn(|a| {
            let centre = spec.origin[a] + 0.5 * resolution * spec.shape[a] as f64;
            (
                ((lo[a] - outside - centre) / resolution).floor() as i64,
                ((hi[a] + outside - centre) / resolution).ceil() as i64,
            )
        });
        Ok(Self {
            scene,
            spec,
            bounds,
        })
    }

    /// The grid the scene was placed on.
    pub fn spec(&self) -> &VoxelGridSpec {
        &self.spec
    }

    /// For every rotation `R`, the translation `t` that best lays `R * model` onto
    /// the scene, and its delta_max; in the order of `rotations`.
    pub fn place(
        &self,
        model_points: &[[f64; 3]],
        rotations: &[Matrix3],
    ) -> Result<Vec<PlacedCandidate>> {
        self.place_peaks(model_points, rotations, 1, 0)
    }

    /// As [`Self::place`] with up to `peaks` translations per rotation, each at
    /// least `min_separation` voxels from the better ones: rotation by rotation,
    /// best peak first.
    pub fn place_peaks(
        &self,
        model_points: &[[f64; 3]],
        rotations: &[Matrix3],
        peaks: usize,
        min_separation: usize,
    ) -> Result<Vec<PlacedCandidate>> {
        if model_points.is_empty() {
            return Err(SpectralError::Empty {
                what: "model points",
                unit: "point",
            });
        }
        if peaks == 0 {
            return Err(SpectralError::OutOfRange {
                what: "peaks per rotation",
                accepted: "at least 1".into(),
                got: "0".into(),
            });
        }
        let spec = self.spec;
        // The rotated model is centred on the grid: shifts then stay within +-n/2.
        let grid_centre: [f64; 3] =
            std::array::from_fn(|a| spec.origin[a] + 0.5 * spec.resolution * spec.shape[a] as f64);
        // The centre of the model's bounding box: a model's bounding radius
        // about it is at most half the box's diagonal, whereas the centroid of
        // a screwdriver sits near its handle, 0.15 m from the tip of a 0.215 m
        // model (and the grid's padding grows with that radius).
        let (lo, hi) = bounding_box(model_points);
        let centre: [f64; 3] = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let per_rotation = rotations
            .par_iter()
            .enumerate()
            .map(|(rotation_index, r)| {
                let turned = rotate(r, &centre);
                let offset: [f64; 3] = std::array::from_fn(|a| grid_centre[a] - turned[a]);
                let placed: Vec<[f64; 3]> = model_points
                    .iter()
                    .map(|p| {
                        let q = rotate(r, p);
                        [q[0] + offset[0], q[1] + offset[1], q[2] + offset[2]]
                    })
                    .collect();
                // A few hundred occupied cells of a scene-sized grid.
                let model =
                    VoxelSpectrum::<f32>::from_ones(spec, &occupied_cells(&placed, &spec)?)?;
                let found = phase_correlate_peaks(
                    &self.scene,
                    &model,
                    peaks,
                    min_separation,
                    Some(&self.bounds),
                )?;
                Ok(found
                    .into_iter()
                    .map(|peak| PlacedCandidate {
                        rotation_index,
                        translation: std::array::from_fn(|a| offset[a] + peak.translation[a]),
                        delta_max: peak.delta_max,
                    })
                    .collect::<Vec<_>>())
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(per_rotation.into_iter().flatten().collect())
    }
}

fn rotate(r: &Matrix3, p: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
}

fn bounding_box(points: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    points.iter().fold(
        ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        |(lo, hi), p| {
            (
                std::array::from_fn(|a| lo[a].min(p[a])),
                std::array::from_fn(|a| hi[a].max(p[a])),
            )
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::euler::zyz_to_matrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn centroid(points: &[[f64; 3]]) -> [f64; 3] {
        let n = points.len() as f64;
        std::array::from_fn(|a| points.iter().map(|p| p[a]).sum::<f64>() / n)
    }

    /// Points on the surface of an L-shaped pair of boxes (no symmetry).
    fn l_shape(count: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..count)
            .map(|i| {
                let (lo, hi) = if i % 3 == 0 {
                    ([0.0, 0.0, 0.0], [0.12, 0.04, 0.03])
                } else {
                    ([0.0, 0.0, 0.0], [0.04, 0.1, 0.06])
                };
                let mut p: [f64; 3] = std::array::from_fn(|a| rng.gen_range(lo[a]..hi[a]));
                let axis = rng.gen_range(0..3);
                p[axis] = if rng.gen_bool(0.5) {
                    lo[axis]
                } else {
                    hi[axis]
                };
                p
            })
            .collect()
    }

    #[test]
    fn the_true_rotation_recovers_the_translation_and_ranks_first() {
        let model = l_shape(6000, 1);
        let r_true = zyz_to_matrix(0.7, 1.1, 2.0);
        let t_true = [0.31, -0.12, 0.05];
        let scene: Vec<[f64; 3]> = l_shape(6000, 2)
            .iter()
            .map(|p| {
                let q = rotate(&r_true, p);
                [q[0] + t_true[0], q[1] + t_true[1], q[2] + t_true[2]]
            })
            .collect();
        let search = TranslationSearch::new(&scene, 0.004, 0.15).unwrap();
        let wrong = zyz_to_matrix(2.0, 0.4, 0.3);
        let placed = search.place(&model, &[wrong, r_true]).unwrap();
        assert!(placed[1].delta_max > placed[0].delta_max);
        for (found, truth) in placed[1].translation.iter().zip(t_true) {
            assert!((found - truth).abs() < 0.006, "{:?}", placed[1]);
        }
    }

    #[test]
    fn a_model_seen_from_above_only_is_placed_though_its_centroid_lies_below_the_scan() {
        // The top 2.5 cm of the L shape (its taller arm): its centroid lies
        // under the scanned box.
        let model = l_shape(8000, 4);
        let (lo, hi) = bounding_box(&model);
        let cut = hi[2] - 0.025;
        let t_true = [0.2, 0.1, -0.05];
        let scene: Vec<[f64; 3]> = l_shape(8000, 5)
            .into_iter()
            .filter(|p| p[2] > cut)
            .map(|p| [p[0] + t_true[0], p[1] + t_true[1], p[2] + t_true[2]])
            .collect();
        assert!(centroid(&model)[2] < cut && lo[2] < cut);
        let c: [f64; 3] = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let radius = model
            .iter()
            .map(|p| (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        let search = TranslationSearch::new(&scene, 0.004, radius).unwrap();
        let identity = zyz_to_matrix(0.0, 0.0, 0.0);
        let placed = search.place(&model, &[identity]).unwrap();
        for (found, truth) in placed[0].translation.iter().zip(t_true) {
            assert!((found - truth).abs() < 0.006, "{:?}", placed[0]);
        }
    }

    #[test]
    fn several_peaks_per_rotation_find_both_copies_of_the_model() {
        let model = l_shape(6000, 3);
        let r = zyz_to_matrix(0.3, 0.9, -1.2);
        let shifts = [[0.31, -0.12, 0.05], [0.05, 0.2, 0.02]];
        let scene: Vec<[f64; 3]> = shifts
            .iter()
            .enumerate()
            .flat_map(|(i, t)| {
                l_shape(4000, 10 + i as u64).into_iter().map(move |p| {
                    let q = rotate(&r, &p);
                    [q[0] + t[0], q[1] + t[1], q[2] + t[2]]
                })
            })
            .collect();
        let search = TranslationSearch::new(&scene, 0.004, 0.15).unwrap();
        let placed = search.place_peaks(&model, &[r], 2, 5).unwrap();
        assert_eq!(placed.len(), 2);
        assert!(placed[0].delta_max >= placed[1].delta_max);
        for t in shifts {
            let hit = placed.iter().any(|p| {
                p.translation
                    .iter()
                    .zip(t)
                    .all(|(found, truth)| (found - truth).abs() < 0.006)
            });
            assert!(hit, "{t:?} not among {placed:?}");
        }
        let single = search.place(&model, &[r]).unwrap();
        assert_eq!(single[0], placed[0]);
        assert!(search.place_peaks(&model, &[r], 0, 5).is_err());
    }

    #[test]
    fn rejects_bad_input() {
        assert!(TranslationSearch::new(&[], 0.004, 0.1).is_err());
        assert!(TranslationSearch::new(&[[0.0; 3]], 0.004, f64::NAN).is_err());
        let search = TranslationSearch::new(&[[0.0; 3], [0.1, 0.1, 0.1]], 0.01, 0.05).unwrap();
        assert!(search.place(&[], &[zyz_to_matrix(0.0, 0.0, 0.0)]).is_err());
    }
}

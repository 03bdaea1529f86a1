//! Pose candidates from scene regions the size of the object.
//!
//! The EGI of a whole heap is a sum over every object in it, so the model's
//! true rotation is often no peak of the whole-scene correlation at all.
//! Around the object itself its surface dominates: the same correlation (eqs.
//! correlation_so3 to rotation_candidates) on the EGI of a ball of scene
//! points about the model's size puts a peak within a degree or two of the
//! truth. So the scene is covered with such balls (centred on the occupied
//! cells of a grid of spacing [`REGION_SPACING`] radii); each gives its best
//! rotations, and the phase correlation of the rotated model with that ball
//! alone gives their translations. Regions are independent and run in
//! parallel; the candidates come back region by region in the order of the
//! centres (voxel-key order), in the order of the region's rotations.

use num_complex::Complex64;
use rayon::prelude::*;

use crate::downsample::voxel_downsample;
use crate::egi::{egi_of_cells, normal_cells};
use crate::error::{Result, SpectralError};
use crate::euler::Matrix3;
use crate::kdtree::check_finite;
use crate::pose_search::TranslationSearch;
use crate::sht::{self, bandwidth_of_coefficients};
use crate::so3_correlation::so3_correlation;
use crate::so3_peaks::{rotation_peaks, PeakOptions};

/// Balls of this many model radii...
pub const REGION_RADIUS: f64 = 1.2;
/// ...centred on a grid of this many radii.
pub const REGION_SPACING: f64 = 1.0;
/// Regions with fewer scene points than this are skipped (nothing to match).
pub const MIN_REGION_POINTS: usize = 60;

/// How to cut and search the regions.
#[derive(Debug, Clone, Copy)]
pub struct RegionOptions {
    /// Bounding radius of the model about the centre of its bounding box (metres).
    pub radius: f64,
    /// Voxel edge of the translation search (metres).
    pub search_voxel: f64,
    /// Rotations kept per region.
    pub rotations_per_region: usize,
    /// Rotations of one region are at least this far apart (radians).
    pub min_separation: f64,
}

/// One pose hypothesis `T_scene_model = [rotation | translation]` of a region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionalCandidate {
    pub rotation: Matrix3,
    pub translation: [f64; 3],
    /// Peak height of the region's phase correlation (relative to its grid).
    pub delta_max: f64,
}

/// The candidates of every region of the scene (see the module documentation).
/// `model_lm` are the harmonic coefficients of the model's EGI (their
/// bandwidth is that of the regions' correlations), `model_points` the model
/// at the search resolution.
///
/// Errors: empty or non-finite clouds, lengths that differ, a zero normal,
/// coefficients of no real function, options out of range.
pub fn regional_candidates(
    scene_points: &[[f64; 3]],
    scene_normals: &[[f64; 3]],
    model_lm: &[Complex64],
    model_points: &[[f64; 3]],
    options: &RegionOptions,
) -> Result<Vec<RegionalCandidate>> {
    let bandwidth = bandwidth_of_coefficients(model_lm.len())?;
    validate(scene_points, scene_normals, model_points, options)?;
    let radius = options.radius;
    let centres = voxel_downsample(scene_points, None, None, REGION_SPACING * radius)?.points;
    let reach = REGION_RADIUS * radius;
    let peak_options = PeakOptions {
        threshold: f64::NEG_INFINITY,
        max_peaks: options.rotations_per_region,
        min_separation: options.min_separation,
        refine: true,
    };
    // Each scene normal's EGI cell, once for all the regions that hold it.
    let cells = normal_cells(scene_normals, bandwidth)?;
    let per_region = centres
        .par_iter()
        .map(|&centre| {
            // A scan of every point is cheaper than a tree query here (balls
            // hold a good share of the scene) and keeps the input order.
            let inside: Vec<usize> = (0..scene_points.len())
                .filter(|&i| dist_sq(scene_points[i], centre) < reach * reach)
                .collect();
            if inside.len() < MIN_REGION_POINTS {
                return Ok(Vec::new());
            }
            let points: Vec<[f64; 3]> = inside.iter().map(|&i| scene_points[i]).collect();
            let f_lm = sht::forward(
                &egi_of_cells(inside.iter().map(|&i| cells[i]), bandwidth),
                bandwidth,
            )?;
            let peaks = rotation_peaks(&so3_correlation(&f_lm, model_lm)?, &peak_options)?;
            let rotations: Vec<Matrix3> = peaks.iter().map(|p| p.rotation).collect();
            let region = voxel_downsample(&points, None, None, options.search_voxel)?.points;
            let search = TranslationSearch::new(&region, options.search_voxel, radius)?;
            let placed = search.place(model_points, &rotations)?;
            Ok(placed
                .into_iter()
                .map(|p| RegionalCandidate {
                    rotation: rotations[p.rotation_index],
                    translation: p.translation,
                    delta_max: p.delta_max,
                })
                .collect::<Vec<_>>())
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(per_region.into_iter().flatten().collect())
}

fn dist_sq(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]) * (a[k] - b[k])).sum()
}

fn validate(
    scene_points: &[[f64; 3]],
    scene_normals: &[[f64; 3]],
    model_points: &[[f64; 3]],
    options: &RegionOptions,
) -> Result<()> {
    if scene_normals.len() != scene_points.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "scene normals",
            expected: format!("one per scene point ({})", scene_points.len()),
            got: format!("{} normals", scene_normals.len()),
        });
    }
    check_finite(scene_points, "scene points")?;
    if model_points.is_empty() {
        return Err(SpectralError::Empty {
            what: "model points",
            unit: "point",
        });
    }
    for (what, value) in [
        ("model radius", options.radius),
        ("search voxel", options.search_voxel),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SpectralError::OutOfRange {
                what,
                accepted: "a finite length > 0 (metres)".into(),
                got: value.to_string(),
            });
        }
    }
    if options.rotations_per_region == 0 {
        return Err(SpectralError::OutOfRange {
            what: "rotations per region",
            accepted: "at least 1".into(),
            got: "0".into(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::egi::egi;
    use crate::euler::{rotation_angle_between, zyz_to_matrix};
    use crate::test_shapes::three_boxes;

    fn rotate(r: &Matrix3, p: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
    }

    fn posed(
        points: &[[f64; 3]],
        normals: &[[f64; 3]],
        r: &Matrix3,
        t: [f64; 3],
    ) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let p = points
            .iter()
            .map(|&p| {
                let q = rotate(r, p);
                [q[0] + t[0], q[1] + t[1], q[2] + t[2]]
            })
            .collect();
        (p, normals.iter().map(|&n| rotate(r, n)).collect())
    }

    fn bounding_radius(points: &[[f64; 3]]) -> f64 {
        let n = points.len() as f64;
        let c: [f64; 3] = std::array::from_fn(|a| points.iter().map(|p| p[a]).sum::<f64>() / n);
        points
            .iter()
            .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt())
            .fold(0.0, f64::max)
    }

    struct Setup {
        scene: (Vec<[f64; 3]>, Vec<[f64; 3]>),
        model_lm: Vec<Complex64>,
        model_search: Vec<[f64; 3]>,
        options: RegionOptions,
    }

    /// Two copies of the model, one posed at `truth`, one elsewhere.
    fn setup(truth: (Matrix3, [f64; 3])) -> Setup {
        let (points, normals) = three_boxes(6000, 4);
        let radius = bounding_radius(&points);
        let (mut scene_p, mut scene_n) = posed(&points, &normals, &truth.0, truth.1);
        let other = posed(
            &points,
            &normals,
            &zyz_to_matrix(2.0, 0.5, 1.0),
            [0.6, 0.1, 0.0],
        );
        scene_p.extend(other.0);
        scene_n.extend(other.1);
        let bandwidth = 16;
        let model_lm = sht::forward(&egi(&normals, bandwidth).unwrap(), bandwidth).unwrap();
        let search_voxel = 0.01;
        let model_search = voxel_downsample(&points, None, None, search_voxel)
            .unwrap()
            .points;
        let options = RegionOptions {
            radius,
            search_voxel,
            rotations_per_region: 3,
            min_separation: 0.15,
        };
        Setup {
            scene: (scene_p, scene_n),
            model_lm,
            model_search,
            options,
        }
    }

    #[test]
    fn a_region_around_the_model_finds_its_pose() {
        let truth = (zyz_to_matrix(0.7, 1.1, 2.0), [0.1, -0.05, 0.02]);
        let s = setup(truth);
        let found = regional_candidates(
            &s.scene.0,
            &s.scene.1,
            &s.model_lm,
            &s.model_search,
            &s.options,
        )
        .unwrap();
        let hit = found.iter().any(|c| {
            let dt: f64 = (0..3)
                .map(|a| (c.translation[a] - truth.1[a]).powi(2))
                .sum();
            rotation_angle_between(&c.rotation, &truth.0) < 0.1 && dt.sqrt() < 0.015
        });
        assert!(hit, "no candidate near the truth among {}", found.len());
    }

    /// The parallel search equals a slow serial one: brute-force balls, then
    /// the same steps region by region.
    #[test]
    fn equals_a_serial_region_by_region_search() {
        let s = setup((zyz_to_matrix(0.3, 0.9, -1.2), [0.0, 0.1, 0.0]));
        let (points, normals) = &s.scene;
        let o = s.options;
        let fast = regional_candidates(points, normals, &s.model_lm, &s.model_search, &o).unwrap();
        let reach = REGION_RADIUS * o.radius;
        let centres = voxel_downsample(points, None, None, REGION_SPACING * o.radius)
            .unwrap()
            .points;
        let mut slow = Vec::new();
        let mut regions = 0;
        for c in centres {
            let inside: Vec<usize> = (0..points.len())
                .filter(|&i| {
                    (0..3).map(|a| (points[i][a] - c[a]).powi(2)).sum::<f64>() < reach * reach
                })
                .collect();
            if inside.len() < MIN_REGION_POINTS {
                continue;
            }
            let p: Vec<[f64; 3]> = inside.iter().map(|&i| points[i]).collect();
            let n: Vec<[f64; 3]> = inside.iter().map(|&i| normals[i]).collect();
            let f_lm = sht::forward(&egi(&n, 16).unwrap(), 16).unwrap();
            let peaks = rotation_peaks(
                &so3_correlation(&f_lm, &s.model_lm).unwrap(),
                &PeakOptions {
                    threshold: f64::NEG_INFINITY,
                    max_peaks: o.rotations_per_region,
                    min_separation: o.min_separation,
                    refine: true,
                },
            )
            .unwrap();
            let rotations: Vec<Matrix3> = peaks.iter().map(|p| p.rotation).collect();
            let grid = voxel_downsample(&p, None, None, o.search_voxel)
                .unwrap()
                .points;
            let search = TranslationSearch::new(&grid, o.search_voxel, o.radius).unwrap();
            for placed in search.place(&s.model_search, &rotations).unwrap() {
                slow.push(RegionalCandidate {
                    rotation: rotations[placed.rotation_index],
                    translation: placed.translation,
                    delta_max: placed.delta_max,
                });
            }
            regions += 1;
        }
        assert!(regions > 1);
        assert_eq!(fast, slow);
    }

    #[test]
    fn rejects_bad_input() {
        let s = setup((zyz_to_matrix(0.0, 0.0, 0.0), [0.0; 3]));
        let (p, n) = &s.scene;
        let run = |o: &RegionOptions, normals: &[[f64; 3]], model: &[[f64; 3]]| {
            regional_candidates(p, normals, &s.model_lm, model, o)
        };
        assert!(run(&s.options, &n[1..], &s.model_search).is_err());
        assert!(run(&s.options, n, &[]).is_err());
        for bad in [
            RegionOptions {
                radius: 0.0,
                ..s.options
            },
            RegionOptions {
                search_voxel: f64::NAN,
                ..s.options
            },
            RegionOptions {
                rotations_per_region: 0,
                ..s.options
            },
        ] {
            assert!(run(&bad, n, &s.model_search).is_err());
        }
        assert!(regional_candidates(p, n, &s.model_lm[1..], &s.model_search, &s.options).is_err());
    }
}

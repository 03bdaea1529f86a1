//! Scoring a pose by how well the model's visible surface is explained by
//! the scene.
//!
//! Under `T_scene_model`, a model point *faces* the cameras when its rotated
//! normal points towards at least one viewpoint (`n . (v - p) > 0`); only such
//! points could have been seen, so only they count. A facing point is
//! *explained* when some scene point lies within the inlier distance of it
//! with a normal that agrees (`n . n_q > normal_cos`). The fitness is
//! explained / facing, in `[0, 1]`.
//!
//! Self-occlusion is not modelled: a facing point hidden behind another part
//! of the model still counts, which lowers the fitness of concave shapes the
//! same way for every pose.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::icp::{validate_cloud, validate_points, SceneIndex};
use crate::rigid::{add, apply, dot, rigid_parts, sub, Transform};
use crate::visibility::{check_depth_tolerance, DepthMaps};

/// From this many model points on, the points are scored in parallel.
const PARALLEL_MIN_POINTS: usize = 4096;

/// The fitness of a pose and the counts behind it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fitness {
    /// `explained / facing`, in `[0, 1]`; 0 when no point faces a viewpoint.
    pub fitness: f64,
    /// Model points whose transformed normal faces at least one viewpoint.
    pub facing: usize,
    /// Facing points with an agreeing scene point within the inlier distance.
    pub explained: usize,
}

/// The visible-surface fitness of `t_scene_model` (see the module
/// documentation). Model normals need not be unit length.
///
/// Errors: empty model or viewpoints, lengths that differ, NaN or infinite
/// values, a zero normal, a transform that is not rigid, an `inlier_distance`
/// that is not finite and positive, a `normal_cos` outside `[-1, 1]`.
pub fn visible_surface_fitness(
    scene: &SceneIndex,
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    t_scene_model: Transform,
    viewpoints: &[[f64; 3]],
    inlier_distance: f64,
    normal_cos: f64,
) -> Result<Fitness> {
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    let (rotation, translation) = rigid_parts(&t_scene_model, "t_scene_model")?;
    validate_points(viewpoints, "viewpoints")?;
    check_tolerances(inlier_distance, normal_cos)?;
    let explains = Explains::new(scene, inlier_distance);
    let count = |(p, n): (&[f64; 3], &[f64; 3])| {
        counts(
            &explains,
            viewpoints,
            normal_cos,
            &rotation,
            translation,
            p,
            n,
        )
    };
    let (facing, explained) = if model_points.len() >= PARALLEL_MIN_POINTS {
        model_points
            .par_iter()
            .zip(model_normals.par_iter())
            .with_min_len(512)
            .map(count)
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    } else {
        model_points
            .iter()
            .zip(&model_normals)
            .map(count)
            .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    };
    Ok(Fitness::from_counts(facing, explained))
}

/// The visible-surface fitness of many poses of one model (a candidate list),
/// in the order of `transforms`; the poses run in parallel, each serially.
///
/// Errors as for [`visible_surface_fitness`], naming the first bad transform.
pub fn visible_surface_fitness_batch(
    scene: &SceneIndex,
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    transforms: &[Transform],
    viewpoints: &[[f64; 3]],
    inlier_distance: f64,
    normal_cos: f64,
) -> Result<Vec<Fitness>> {
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    validate_points(viewpoints, "viewpoints")?;
    check_tolerances(inlier_distance, normal_cos)?;
    let parts = rigid_parts_of(transforms)?;
    let explains = Explains::new(scene, inlier_distance);
    Ok(parts
        .par_iter()
        .map(|(rotation, translation)| {
            let (facing, explained) = model_points
                .iter()
                .zip(&model_normals)
                .map(|(p, n)| {
                    counts(
                        &explains,
                        viewpoints,
                        normal_cos,
                        rotation,
                        *translation,
                        p,
                        n,
                    )
                })
                .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
            Fitness::from_counts(facing, explained)
        })
        .collect())
}

/// For each model point under `t_scene_model`, whether the scene explains it:
/// a scene point within `inlier_distance` whose normal agrees with the point's
/// (`n . n_q > normal_cos`). Facing is not judged here: the caller decides
/// which points could have been seen.
///
/// Errors as for [`visible_surface_fitness`].
pub fn explained_points(
    scene: &SceneIndex,
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    t_scene_model: Transform,
    inlier_distance: f64,
    normal_cos: f64,
) -> Result<Vec<bool>> {
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    let (rotation, translation) = rigid_parts(&t_scene_model, "t_scene_model")?;
    check_tolerances(inlier_distance, normal_cos)?;
    let explains = Explains::new(scene, inlier_distance);
    let test = |(p, n): (&[f64; 3], &[f64; 3])| {
        explains.point(
            add(apply(&rotation, *p), translation),
            apply(&rotation, *n),
            normal_cos,
        )
    };
    Ok(if model_points.len() >= PARALLEL_MIN_POINTS {
        model_points
            .par_iter()
            .zip(model_normals.par_iter())
            .with_min_len(512)
            .map(test)
            .collect()
    } else {
        model_points.iter().zip(&model_normals).map(test).collect()
    })
}

/// The score by which the pose estimator judges a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibleScore {
    /// Explained share of the model points the cameras could have seen (see
    /// [`crate::visibility`]); an explained point counts as seen even where
    /// the depth maps say hidden. 0 when no point is judged.
    pub score: f64,
    /// Explained share of all the model's points, seen or not.
    pub explained_share: f64,
}

/// [`VisibleScore`] of each of `transforms` (`T_scene_model`), in parallel
/// over the poses; `depth_tolerance` is the slack (m) of the visibility tests.
///
/// Errors as for [`visible_surface_fitness`], and a `depth_tolerance` that is
/// not finite and >= 0.
#[allow(clippy::too_many_arguments)]
pub fn visible_surface_scores(
    scene: &SceneIndex,
    maps: &DepthMaps,
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    transforms: &[Transform],
    inlier_distance: f64,
    normal_cos: f64,
    depth_tolerance: f64,
) -> Result<Vec<VisibleScore>> {
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    check_tolerances(inlier_distance, normal_cos)?;
    check_depth_tolerance(depth_tolerance)?;
    let parts = rigid_parts_of(transforms)?;
    let explains = Explains::new(scene, inlier_distance);
    Ok(parts
        .par_iter()
        .map(|(rotation, translation)| {
            let points: Vec<[f64; 3]> = model_points
                .iter()
                .map(|p| add(apply(rotation, *p), *translation))
                .collect();
            let normals: Vec<[f64; 3]> =
                model_normals.iter().map(|n| apply(rotation, *n)).collect();
            let visible = maps.visible(&points, &normals, depth_tolerance);
            let (mut judged, mut hits) = (0usize, 0usize);
            for ((p, n), seen) in points.iter().zip(&normals).zip(visible) {
                let explained = explains.point(*p, *n, normal_cos);
                judged += usize::from(seen || explained);
                hits += usize::from(explained);
            }
            VisibleScore {
                score: if judged == 0 {
                    0.0
                } else {
                    hits as f64 / judged as f64
                },
                explained_share: hits as f64 / points.len() as f64,
            }
        })
        .collect())
}

/// The scene-side test of a point already in scene coordinates.
struct Explains<'a> {
    scene: &'a SceneIndex,
    radius: f64,
}

impl<'a> Explains<'a> {
    fn new(scene: &'a SceneIndex, radius: f64) -> Self {
        Self { scene, radius }
    }

    fn point(&self, p: [f64; 3], n: [f64; 3], normal_cos: f64) -> bool {
        let (normals, tree) = (self.scene.normals(), self.scene.tree());
        // The nearest point settles most cases; otherwise any point in range.
        let Some(nearest) = tree.nearest_within(p, self.radius) else {
            return false;
        };
        dot(n, normals[nearest.index]) > normal_cos
            || tree.any_within(p, self.radius, |i| dot(n, normals[i]) > normal_cos)
    }
}

fn check_tolerances(inlier_distance: f64, normal_cos: f64) -> Result<()> {
    if !(inlier_distance.is_finite() && inlier_distance > 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "inlier_distance",
            accepted: "finite and positive (metres)".into(),
            got: inlier_distance.to_string(),
        });
    }
    if !(-1.0..=1.0).contains(&normal_cos) {
        return Err(SpectralError::OutOfRange {
            what: "normal_cos",
            accepted: "a cosine in [-1, 1]".into(),
            got: normal_cos.to_string(),
        });
    }
    Ok(())
}

/// (facing, explained) counts of one model point under `[rotation | translation]`:
/// (0, 0) when its normal faces no viewpoint, (1, 1) when the scene explains it.
#[inline]
fn counts(
    explains: &Explains<'_>,
    viewpoints: &[[f64; 3]],
    normal_cos: f64,
    rotation: &[[f64; 3]; 3],
    translation: [f64; 3],
    p: &[f64; 3],
    n: &[f64; 3],
) -> (usize, usize) {
    let p = add(apply(rotation, *p), translation);
    let n = apply(rotation, *n);
    if !viewpoints.iter().any(|v| dot(n, sub(*v, p)) > 0.0) {
        return (0, 0);
    }
    (1, usize::from(explains.point(p, n, normal_cos)))
}

impl Fitness {
    fn from_counts(facing: usize, explained: usize) -> Self {
        let fitness = if facing == 0 {
            0.0
        } else {
            explained as f64 / facing as f64
        };
        Self {
            fitness,
            facing,
            explained,
        }
    }
}

/// A pose as its rotation and translation.
type RigidParts = ([[f64; 3]; 3], [f64; 3]);

/// The rotation and translation of every pose of a batch (errors name `transforms`).
fn rigid_parts_of(transforms: &[Transform]) -> Result<Vec<RigidParts>> {
    transforms
        .iter()
        .map(|t| rigid_parts(t, "transforms"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::*;

    fn truth() -> Transform {
        pose([0.3, -0.5, 0.8], 40.0, [0.2, -0.1, 0.6])
    }

    /// A scene seen from `camera` (points facing it) and the model.
    #[allow(clippy::type_complexity)]
    fn setup(camera: [f64; 3]) -> (SceneIndex, Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let (mp, mn) = three_boxes(20000, 21);
        let (sp, sn) = three_boxes(40000, 22);
        let (sp, sn) = transform_cloud(&truth(), &sp, &sn, 0.0005, 23);
        let (vp, vn): (Vec<_>, Vec<_>) = sp
            .iter()
            .zip(&sn)
            .filter(|(p, n)| dot(**n, sub(camera, **p)) > 0.0)
            .map(|(p, n)| (*p, *n))
            .unzip();
        (SceneIndex::new(&vp, &vn).unwrap(), mp, mn)
    }

    #[test]
    fn true_pose_fits_and_shifted_pose_does_not() {
        let camera = [0.2, -0.6, 1.0];
        let (scene, mp, mn) = setup(camera);
        let good =
            visible_surface_fitness(&scene, &mp, &mn, truth(), &[camera], 0.003, 0.8).unwrap();
        assert!(good.fitness > 0.97, "{good:?}");
        assert!(good.facing > 4000 && good.facing < 16000, "{good:?}");
        assert!(good.explained <= good.facing);
        let shifted = mul(&pose([0.0, 0.0, 1.0], 0.0, [0.02, 0.0, 0.0]), &truth());
        let bad =
            visible_surface_fitness(&scene, &mp, &mn, shifted, &[camera], 0.003, 0.8).unwrap();
        assert!(bad.fitness < 0.6, "{bad:?}");
        assert!(bad.fitness < good.fitness - 0.35);
    }

    #[test]
    fn only_facing_points_count() {
        let camera = [0.2, -0.6, 1.0];
        let (scene, mp, mn) = setup(camera);
        let centre = [truth()[0][3], truth()[1][3], truth()[2][3]];
        // The opposite camera sees the other half: no scene point there.
        let behind = add(centre, sub(centre, camera));
        let front =
            visible_surface_fitness(&scene, &mp, &mn, truth(), &[camera], 0.003, 0.8).unwrap();
        let back =
            visible_surface_fitness(&scene, &mp, &mn, truth(), &[behind], 0.003, 0.8).unwrap();
        assert!(back.fitness < 0.05, "{back:?}");
        // Both cameras together: every point faces one of them.
        let both =
            visible_surface_fitness(&scene, &mp, &mn, truth(), &[camera, behind], 0.003, 0.8)
                .unwrap();
        assert_eq!(both.facing, mp.len());
        assert!(front.facing + back.facing >= mp.len() - mp.len() / 50);
        assert!((both.explained as i64 - front.explained as i64).abs() < 50);
    }

    #[test]
    fn small_inputs_run_serially_and_agree() {
        let (mp, mn) = three_boxes(1000, 31);
        let scene = SceneIndex::new(&mp, &mn).unwrap();
        let id = pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]);
        let all =
            visible_surface_fitness(&scene, &mp, &mn, id, &[[0.0, 0.0, 1.0]], 1e-6, 0.9).unwrap();
        assert_eq!(all.fitness, 1.0);
        assert_eq!(all.explained, all.facing);
        // Normals flipped: nothing agrees.
        let flipped: Vec<[f64; 3]> = mn.iter().map(|n| [-n[0], -n[1], -n[2]]).collect();
        let none =
            visible_surface_fitness(&scene, &mp, &flipped, id, &[[0.0, 0.0, 1.0]], 1e-6, 0.9)
                .unwrap();
        assert_eq!(none.explained, 0);
        // A viewpoint that nothing faces.
        let single = visible_surface_fitness(
            &scene,
            &[[0.0; 3]],
            &[[0.0, 0.0, 1.0]],
            id,
            &[[0.0, 0.0, -1.0]],
            0.01,
            0.5,
        )
        .unwrap();
        assert_eq!(
            (single.fitness, single.facing, single.explained),
            (0.0, 0, 0)
        );
    }

    #[test]
    fn explained_points_agree_with_the_fitness_counts() {
        let camera = [0.2, -0.6, 1.0];
        let (scene, mp, mn) = setup(camera);
        let mask = explained_points(&scene, &mp, &mn, truth(), 0.003, 0.8).unwrap();
        assert_eq!(mask.len(), mp.len());
        let facing: Vec<bool> = mp
            .iter()
            .zip(&mn)
            .map(|(p, n)| {
                let t = truth();
                let (r, tr) = rigid_parts(&t, "t").unwrap();
                dot(apply(&r, *n), sub(camera, add(apply(&r, *p), tr))) > 0.0
            })
            .collect();
        let fit =
            visible_surface_fitness(&scene, &mp, &mn, truth(), &[camera], 0.003, 0.8).unwrap();
        let explained_facing = mask.iter().zip(&facing).filter(|(m, f)| **m && **f).count();
        assert_eq!(explained_facing, fit.explained);
        assert!(explained_points(&scene, &mp, &mn, truth(), 0.0, 0.8).is_err());
    }

    #[test]
    fn batch_fitness_equals_one_pose_at_a_time() {
        let camera = [0.2, -0.6, 1.0];
        let (scene, mp, mn) = setup(camera);
        let poses = [
            truth(),
            mul(&pose([0.0, 0.0, 1.0], 0.0, [0.02, 0.0, 0.0]), &truth()),
            mul(&pose([1.0, 0.0, 0.0], 30.0, [0.0; 3]), &truth()),
        ];
        let batch =
            visible_surface_fitness_batch(&scene, &mp, &mn, &poses, &[camera], 0.003, 0.8).unwrap();
        for (t, b) in poses.iter().zip(&batch) {
            let one = visible_surface_fitness(&scene, &mp, &mn, *t, &[camera], 0.003, 0.8).unwrap();
            assert_eq!(one, *b);
        }
        let mut bad = poses;
        bad[2][0][0] = f64::NAN;
        assert!(
            visible_surface_fitness_batch(&scene, &mp, &mn, &bad, &[camera], 0.003, 0.8).is_err()
        );
    }

    #[test]
    fn rejects_bad_input() {
        let (p, n) = three_boxes(500, 41);
        let scene = SceneIndex::new(&p, &n).unwrap();
        let id = pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]);
        let v = [[0.0, 0.0, 1.0]];
        let f = |mp: &[[f64; 3]], mn: &[[f64; 3]], t, vs: &[[f64; 3]], d, c| {
            visible_surface_fitness(&scene, mp, mn, t, vs, d, c)
        };
        assert!(matches!(
            f(&[], &[], id, &v, 0.01, 0.5),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            f(&p, &n, id, &[], 0.01, 0.5),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            f(&p, &n[1..], id, &v, 0.01, 0.5),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            f(&p, &n, id, &[[f64::NAN, 0.0, 0.0]], 0.01, 0.5),
            Err(SpectralError::NonFinite {
                what: "viewpoints",
                ..
            })
        ));
        let mut sheared = id;
        sheared[0][1] = 0.3;
        assert!(matches!(
            f(&p, &n, sheared, &v, 0.01, 0.5),
            Err(SpectralError::OutOfRange { .. })
        ));
        for d in [0.0, -0.1, f64::NAN] {
            assert!(matches!(
                f(&p, &n, id, &v, d, 0.5),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
        for c in [1.5, -2.0, f64::NAN] {
            assert!(matches!(
                f(&p, &n, id, &v, 0.01, c),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
    }

    /// The batch score is the explained share of the points that are seen or
    /// explained, composed here from the single-pose pieces.
    #[test]
    fn scores_compose_explained_points_and_visibility() {
        use crate::visibility::{Camera, DepthMaps};
        let camera = [0.2, -0.6, 1.0];
        let (scene, mp, mn) = setup(camera);
        let maps = DepthMaps::new(scene.points(), &[Camera::Position(camera)], 0.004).unwrap();
        let shifted = mul(&pose([0.0, 0.0, 1.0], 10.0, [0.01, 0.0, 0.0]), &truth());
        let poses = [truth(), shifted];
        let scores =
            visible_surface_scores(&scene, &maps, &mp, &mn, &poses, 0.003, 0.8, 0.008).unwrap();
        for (t, got) in poses.iter().zip(&scores) {
            let explained = explained_points(&scene, &mp, &mn, *t, 0.003, 0.8).unwrap();
            let (r, tr) = rigid_parts(t, "t").unwrap();
            let points: Vec<[f64; 3]> = mp.iter().map(|p| add(apply(&r, *p), tr)).collect();
            let normals: Vec<[f64; 3]> = mn.iter().map(|n| apply(&r, *n)).collect();
            let visible = maps.visible(&points, &normals, 0.008);
            let judged = (0..mp.len())
                .filter(|&i| visible[i] || explained[i])
                .count();
            let hits = explained.iter().filter(|&&e| e).count();
            assert_eq!(got.score, hits as f64 / judged as f64);
            assert_eq!(got.explained_share, hits as f64 / mp.len() as f64);
        }
        assert!(
            scores[0].score > 0.95 && scores[1].score < 0.6,
            "{scores:?}"
        );
        assert!(visible_surface_scores(&scene, &maps, &mp, &mn, &poses, 0.003, 0.8, -1.0).is_err());
    }
}

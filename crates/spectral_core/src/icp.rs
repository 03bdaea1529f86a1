//! Point-to-plane ICP: refines a rigid pose `T_scene_model` of a model point
//! set against a scene with normals, using the scene's kd-tree for the
//! correspondence search.
//!
//! Each iteration
//! 1. transforms the model points (and normals) by the current pose,
//! 2. pairs each with its nearest scene point, keeping the pair only when it
//!    is within the correspondence distance and the rotated model normal
//!    agrees with the scene normal (`dot >= NORMAL_AGREEMENT`),
//! 3. linearises the point-to-plane residual `(R p + t - q) . n_q` for a small
//!    rotation `w` about the centroid `c` of the transformed model and a
//!    translation `dt`, giving the rows `[(p' - c) x n_q, n_q]`,
//! 4. solves the 6x6 normal equations by a hand-written Cholesky
//!    factorisation (with a tiny ridge, so that directions the scene does not
//!    constrain, such as sliding along a plane, stay put rather than blow up),
//! 5. applies the increment with the exact rotation of `w` (Rodrigues) and
//!    re-orthonormalises the rotation.
//!
//! It stops when the increment is below both convergence thresholds (after
//! shrinking the correspondence distance to its floor when `shrink` is set),
//! when fewer than six pairs remain, or after `max_iterations`.
//!
//! [`SceneIndex`] owns a scene's points, unit normals and kd-tree, built once
//! and shared by many ICP runs and fitness scores
//! ([`crate::pose_score::visible_surface_fitness`]).

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::kdtree::{check_finite, KdTree, Neighbour};
use crate::rigid::*;

/// Smallest cosine between a rotated model normal and a scene normal for the
/// pair to be used (60 degrees).
pub const NORMAL_AGREEMENT: f64 = 0.5;

/// With `shrink`, the correspondence distance is halved down to this fraction
/// of [`IcpOptions::max_correspondence_distance`].
pub const SHRINK_FLOOR_FRACTION: f64 = 0.25;

/// A model point without a scene match in the last pass.
const NO_MATCH: u32 = u32::MAX;

/// Normals shorter than this cannot be normalised.
const MIN_NORMAL_LENGTH: f64 = 1e-12;

/// From this many model points on, correspondences are searched in parallel.
const PARALLEL_MIN_POINTS: usize = 4096;

/// Model points per parallel work item; the partial sums of the chunks are
/// added in order, so results do not depend on the thread count.
const CHUNK: usize = 1024;

/// Ridge added to the normal equations, relative to their mean diagonal.
const RIDGE: f64 = 1e-9;

/// Settings of [`icp_point_to_plane`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpOptions {
    /// Most linearise-and-solve steps (0: only evaluate the initial pose).
    pub max_iterations: usize,
    /// Pairs farther apart than this (metres) are rejected.
    pub max_correspondence_distance: f64,
    /// On convergence, halve the correspondence distance (down to
    /// [`SHRINK_FLOOR_FRACTION`] of the maximum) and go on, rather than stop.
    pub shrink: bool,
    /// Convergence when the translation increment is below this (metres)...
    pub convergence_translation: f64,
    /// ...and the rotation increment below this (radians).
    pub convergence_rotation: f64,
}

impl Default for IcpOptions {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            max_correspondence_distance: 0.01,
            shrink: false,
            convergence_translation: 1e-5,
            convergence_rotation: 1e-5,
        }
    }
}

/// Outcome of [`icp_point_to_plane`]. `rmse` and `inlier_fraction` describe
/// the returned transform, with the correspondence distance in force at the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// The refined `T_scene_model`.
    pub transform: Transform,
    /// Root mean square point-to-plane residual of the accepted pairs
    /// (metres); infinite when no pair is accepted.
    pub rmse: f64,
    /// Accepted pairs over model points, in `[0, 1]`.
    pub inlier_fraction: f64,
    /// Linearise-and-solve steps taken.
    pub iterations: usize,
}

/// A scene prepared for many ICP runs and fitness scores: its points, unit
/// normals and kd-tree.
#[derive(Debug, Clone)]
pub struct SceneIndex {
    points: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    tree: KdTree,
}

impl SceneIndex {
    /// Indexes a scene; the normals are normalised.
    ///
    /// Errors: empty, lengths differ, NaN or infinite values, a zero normal.
    pub fn new(points: &[[f64; 3]], normals: &[[f64; 3]]) -> Result<Self> {
        let normals = validate_cloud(points, normals, "scene_points", "scene_normals")?;
        let tree = KdTree::build(points)?;
        Ok(Self {
            points: points.to_vec(),
            normals,
            tree,
        })
    }

    /// The scene points.
    pub fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    /// The unit scene normals.
    pub fn normals(&self) -> &[[f64; 3]] {
        &self.normals
    }

    /// The kd-tree over [`SceneIndex::points`].
    pub fn tree(&self) -> &KdTree {
        &self.tree
    }

    /// Number of scene points (at least one).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a scene holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// [`icp_point_to_plane`] against this scene.
    pub fn icp(
        &self,
        model_points: &[[f64; 3]],
        model_normals: &[[f64; 3]],
        initial: Transform,
        options: &IcpOptions,
    ) -> Result<IcpResult> {
        let model_normals =
            validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
        let (rotation, translation) = rigid_parts(&initial, "initial")?;
        validate_options(options)?;
        Ok(run_icp(
            &self.tree,
            &self.points,
            &self.normals,
            model_points,
            &model_normals,
            rotation,
            translation,
            options,
        ))
    }

    /// [`SceneIndex::icp`] from each of `initials`, in parallel over the poses.
    pub fn icp_batch(
        &self,
        model_points: &[[f64; 3]],
        model_normals: &[[f64; 3]],
        initials: &[Transform],
        options: &IcpOptions,
    ) -> Result<Vec<IcpResult>> {
        initials
            .par_iter()
            .map(|initial| self.icp(model_points, model_normals, *initial, options))
            .collect()
    }
}

/// Point-to-plane ICP of the model against the scene from `initial`
/// (`T_scene_model`); see the module documentation. `scene_tree` must be
/// built over `scene_points`. Normals need not be unit length.
///
/// Errors: an empty set, lengths that differ (including the tree's), NaN or
/// infinite values, a zero normal, an `initial` that is not rigid, and options
/// out of range (distance not finite and positive, thresholds negative).
pub fn icp_point_to_plane(
    scene_tree: &KdTree,
    scene_points: &[[f64; 3]],
    scene_normals: &[[f64; 3]],
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    initial: Transform,
    options: &IcpOptions,
) -> Result<IcpResult> {
    let scene_normals =
        validate_cloud(scene_points, scene_normals, "scene_points", "scene_normals")?;
    if scene_tree.len() != scene_points.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "scene_tree",
            expected: format!("a tree over the {} scene points", scene_points.len()),
            got: format!("a tree over {} points", scene_tree.len()),
        });
    }
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    let (rotation, translation) = rigid_parts(&initial, "initial")?;
    validate_options(options)?;
    Ok(run_icp(
        scene_tree,
        scene_points,
        &scene_normals,
        model_points,
        &model_normals,
        rotation,
        translation,
        options,
    ))
}

/// The ICP loop on validated input (unit normals, orthonormal rotation).
#[allow(clippy::too_many_arguments)]
fn run_icp(
    tree: &KdTree,
    scene_points: &[[f64; 3]],
    scene_normals: &[[f64; 3]],
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    mut rotation: [[f64; 3]; 3],
    mut translation: [f64; 3],
    options: &IcpOptions,
) -> IcpResult {
    let scene = Scene {
        tree,
        points: scene_points,
        normals: scene_normals,
    };
    // Each model point's match of the last pass: a pose moves little from
    // one iteration to the next, so it bounds the next search tightly.
    let mut matches = vec![NO_MATCH; model_points.len()];
    let mut pairs = |rotation: &[[f64; 3]; 3], translation, centre, distance| {
        scene.accumulate(
            model_points,
            model_normals,
            &mut matches,
            rotation,
            translation,
            centre,
            distance,
        )
    };
    let model_centroid = centroid(model_points);
    let floor = options.max_correspondence_distance * SHRINK_FLOOR_FRACTION;
    let mut distance = options.max_correspondence_distance;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        let centre = add(apply(&rotation, model_centroid), translation);
        let sums = pairs(&rotation, translation, centre, distance);
        if sums.count < 6 {
            break;
        }
        let Some(x) = solve_ridge(sums.ata, sums.atb) else {
            break;
        };
        let omega = [x[0], x[1], x[2]];
        let delta = [x[3], x[4], x[5]];
        // p'' = c + R_w (p' - c) + dt, with p' = R p + t.
        let step = rodrigues(omega);
        rotation = orthonormalise(mat_mul(&step, &rotation));
        translation = add(add(apply(&step, sub(translation, centre)), centre), delta);
        iterations += 1;
        if norm(delta) < options.convergence_translation
            && norm(omega) < options.convergence_rotation
        {
            if options.shrink && distance > floor {
                distance = (0.5 * distance).max(floor);
            } else {
                break;
            }
        }
    }
    let centre = add(apply(&rotation, model_centroid), translation);
    let sums = pairs(&rotation, translation, centre, distance);
    let rmse = if sums.count == 0 {
        f64::INFINITY
    } else {
        (sums.residual_sq / sums.count as f64).sqrt()
    };
    IcpResult {
        transform: compose(&rotation, translation),
        rmse,
        inlier_fraction: sums.count as f64 / model_points.len() as f64,
        iterations,
    }
}

/// A run of model points with their normals.
type ModelChunk<'m> = (&'m [[f64; 3]], &'m [[f64; 3]]);

/// The scene side of a correspondence search.
struct Scene<'a> {
    tree: &'a KdTree,
    points: &'a [[f64; 3]],
    normals: &'a [[f64; 3]],
}

/// Normal equations and residual statistics of a set of pairs.
#[derive(Clone, Copy)]
struct Sums {
    ata: [[f64; 6]; 6],
    atb: [f64; 6],
    residual_sq: f64,
    count: usize,
}

impl Sums {
    const ZERO: Sums = Sums {
        ata: [[0.0; 6]; 6],
        atb: [0.0; 6],
        residual_sq: 0.0,
        count: 0,
    };

    fn add(mut self, other: &Sums) -> Sums {
        for (row, other_row) in self.ata.iter_mut().zip(&other.ata) {
            for (a, b) in row.iter_mut().zip(other_row) {
                *a += b;
            }
        }
        for (a, b) in self.atb.iter_mut().zip(&other.atb) {
            *a += b;
        }
        self.residual_sq += other.residual_sq;
        self.count += other.count;
        self
    }
}

impl Scene<'_> {
    /// Pairs every model point (under `R`, `t`) with its nearest scene point,
    /// keeps those within `distance` whose normals agree, and sums the
    /// linearised point-to-plane system about `centre`. `matches` holds each
    /// point's nearest scene point of the last pass ([`NO_MATCH`]: none), the
    /// search's first guess, and is updated.
    #[allow(clippy::too_many_arguments)]
    fn accumulate(
        &self,
        model_points: &[[f64; 3]],
        model_normals: &[[f64; 3]],
        matches: &mut [u32],
        rotation: &[[f64; 3]; 3],
        translation: [f64; 3],
        centre: [f64; 3],
        distance: f64,
    ) -> Sums {
        let chunk_sums = |((points, normals), matches): (ModelChunk, &mut [u32])| -> Sums {
            let mut s = Sums::ZERO;
            for ((p, n), last) in points.iter().zip(normals).zip(matches) {
                let p = add(apply(rotation, *p), translation);
                let found = match *last {
                    NO_MATCH => self.tree.nearest_within(p, distance),
                    j => {
                        let gap = sub(p, self.points[j as usize]);
                        let guess = Neighbour {
                            index: j as usize,
                            dist_sq: dot(gap, gap),
                        };
                        self.tree.nearest_within_from(p, distance, guess)
                    }
                };
                *last = found.map_or(NO_MATCH, |hit| hit.index as u32);
                let Some(hit) = found else {
                    continue;
                };
                let nq = self.normals[hit.index];
                if dot(apply(rotation, *n), nq) < NORMAL_AGREEMENT {
                    continue;
                }
                let r = dot(sub(p, self.points[hit.index]), nq);
                let c = cross(sub(p, centre), nq);
                let row = [c[0], c[1], c[2], nq[0], nq[1], nq[2]];
                for i in 0..6 {
                    for j in i..6 {
                        s.ata[i][j] += row[i] * row[j];
                    }
                    s.atb[i] += row[i] * r;
                }
                s.residual_sq += r * r;
                s.count += 1;
            }
            s
        };
        let mut total = if model_points.len() >= PARALLEL_MIN_POINTS {
            let parts: Vec<Sums> = model_points
                .par_chunks(CHUNK)
                .zip(model_normals.par_chunks(CHUNK))
                .zip(matches.par_chunks_mut(CHUNK))
                .map(chunk_sums)
                .collect();
            parts.iter().fold(Sums::ZERO, |acc, s| acc.add(s))
        } else {
            chunk_sums(((model_points, model_normals), matches))
        };
        for i in 0..6 {
            for j in 0..i {
                total.ata[i][j] = total.ata[j][i];
            }
        }
        total
    }
}

/// Solves `(A + lambda I) x = -b` by Cholesky, with `lambda` a tiny fraction
/// of the mean diagonal; `None` when the factorisation fails (no information).
fn solve_ridge(mut a: [[f64; 6]; 6], b: [f64; 6]) -> Option<[f64; 6]> {
    let trace: f64 = (0..6).map(|i| a[i][i]).sum();
    if !(trace > 0.0 && trace.is_finite()) {
        return None;
    }
    let ridge = RIDGE * trace / 6.0;
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += ridge;
    }
    // A = L L^T, L stored in the lower triangle.
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let s = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                // Also catches NaN.
                if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    // L y = -b, then L^T x = y.
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let s = -b[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>();
        y[i] = s / l[i][i];
    }
    let mut x = [0.0f64; 6];
    for i in (0..6).rev() {
        let s = y[i] - (i + 1..6).map(|k| l[k][i] * x[k]).sum::<f64>();
        x[i] = s / l[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Checks a point set with normals (non-empty, same length, finite, non-zero
/// normals) and returns the unit normals.
pub(crate) fn validate_cloud(
    points: &[[f64; 3]],
    normals: &[[f64; 3]],
    points_what: &'static str,
    normals_what: &'static str,
) -> Result<Vec<[f64; 3]>> {
    if points.is_empty() {
        return Err(SpectralError::Empty {
            what: points_what,
            unit: "point",
        });
    }
    if normals.len() != points.len() {
        return Err(SpectralError::ShapeMismatch {
            what: normals_what,
            expected: format!("({}, 3), one normal per point", points.len()),
            got: format!("({}, 3)", normals.len()),
        });
    }
    check_finite(points, points_what)?;
    check_finite(normals, normals_what)?;
    normals
        .iter()
        .enumerate()
        .map(|(index, n)| {
            let length = norm(*n);
            if length < MIN_NORMAL_LENGTH {
                Err(SpectralError::ZeroNormal { index, length })
            } else {
                Ok([n[0] / length, n[1] / length, n[2] / length])
            }
        })
        .collect()
}

/// Finite, non-empty points (viewpoints and the like).
pub(crate) fn validate_points(points: &[[f64; 3]], what: &'static str) -> Result<()> {
    if points.is_empty() {
        return Err(SpectralError::Empty {
            what,
            unit: "point",
        });
    }
    check_finite(points, what)
}

fn validate_options(options: &IcpOptions) -> Result<()> {
    let d = options.max_correspondence_distance;
    if !(d.is_finite() && d > 0.0) {
        return Err(SpectralError::OutOfRange {
            what: "max_correspondence_distance",
            accepted: "finite and positive (metres)".into(),
            got: d.to_string(),
        });
    }
    for (what, v) in [
        ("convergence_translation", options.convergence_translation),
        ("convergence_rotation", options.convergence_rotation),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(SpectralError::OutOfRange {
                what,
                accepted: "finite and non-negative".into(),
                got: v.to_string(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::*;

    fn truth() -> Transform {
        pose([0.3, -0.5, 0.8], 40.0, [0.2, -0.1, 0.6])
    }

    /// The truth perturbed by 5 degrees and 1 cm.
    fn perturbed() -> Transform {
        mul(&truth(), &pose([1.0, 1.0, -0.4], 5.0, [0.006, -0.008, 0.0]))
    }

    fn options() -> IcpOptions {
        IcpOptions {
            max_iterations: 50,
            max_correspondence_distance: 0.02,
            shrink: true,
            ..IcpOptions::default()
        }
    }

    #[test]
    fn rodrigues_is_a_rotation_about_its_axis() {
        let r = rodrigues([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let p = apply(&r, [1.0, 0.0, 0.0]);
        assert!(norm(sub(p, [0.0, 1.0, 0.0])) < 1e-15);
        let small = rodrigues([1e-10, -2e-10, 3e-10]);
        assert!((determinant(&small) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn recovers_a_perturbed_pose_on_exact_points() {
        let (mp, mn) = three_boxes(20000, 1);
        let (sp, sn) = three_boxes(40000, 2);
        let (sp, sn) = transform_cloud(&truth(), &sp, &sn, 0.0, 3);
        let init = perturbed();
        let (t0, r0) = pose_error(&init, &truth());
        assert!(t0 > 0.009 && r0 > 4.9, "start {t0} m {r0} deg");
        let scene = SceneIndex::new(&sp, &sn).unwrap();
        let out = scene.icp(&mp, &mn, init, &options()).unwrap();
        let (dt, dr) = pose_error(&out.transform, &truth());
        eprintln!("error {:.3e} m, {:.3e} deg: {out:?}", dt, dr);
        assert!(
            dt < 0.5e-3 && dr < 0.1,
            "error {dt} m, {dr} deg after {out:?}"
        );
        assert!(out.inlier_fraction > 0.9, "{out:?}");
        assert!(out.rmse < 1e-4, "{out:?}");
        assert!(out.iterations >= 1 && out.iterations <= 50);
    }

    #[test]
    fn recovers_with_noise_and_a_partial_view() {
        let (mp, mn) = three_boxes(20000, 4);
        let (sp, sn) = three_boxes(40000, 5);
        let (sp, sn) = transform_cloud(&truth(), &sp, &sn, 0.001, 6);
        // A camera on one side sees only the faces turned towards it.
        let camera = [0.2, -0.6, 1.0];
        let (vp, vn): (Vec<_>, Vec<_>) = sp
            .iter()
            .zip(&sn)
            .filter(|(p, n)| dot(**n, sub(camera, **p)) > 0.0)
            .map(|(p, n)| (*p, *n))
            .unzip();
        assert!(vp.len() < sp.len() * 6 / 10 && vp.len() > sp.len() * 3 / 10);
        let scene = SceneIndex::new(&vp, &vn).unwrap();
        let out = scene.icp(&mp, &mn, perturbed(), &options()).unwrap();
        let (dt, dr) = pose_error(&out.transform, &truth());
        eprintln!("error {:.3e} m, {:.3e} deg: {out:?}", dt, dr);
        assert!(
            dt < 2e-3 && dr < 1.0,
            "error {dt} m, {dr} deg after {out:?}"
        );
        assert!(
            out.inlier_fraction > 0.2 && out.inlier_fraction < 0.7,
            "{out:?}"
        );
    }

    #[test]
    fn free_function_matches_scene_index_and_zero_iterations_evaluates() {
        let (mp, mn) = three_boxes(3000, 7);
        let (sp, sn) = three_boxes(5000, 8);
        let (sp, sn) = transform_cloud(&truth(), &sp, &sn, 0.0, 9);
        let tree = KdTree::build(&sp).unwrap();
        let scene = SceneIndex::new(&sp, &sn).unwrap();
        let a = icp_point_to_plane(&tree, &sp, &sn, &mp, &mn, perturbed(), &options()).unwrap();
        let b = scene.icp(&mp, &mn, perturbed(), &options()).unwrap();
        assert_eq!(a, b);
        let zero = IcpOptions {
            max_iterations: 0,
            ..IcpOptions::default()
        };
        let c = scene.icp(&mp, &mn, truth(), &zero).unwrap();
        assert_eq!(c.iterations, 0);
        assert_eq!(
            c.transform,
            compose(&rigid_parts(&truth(), "t").unwrap().0, [0.2, -0.1, 0.6])
        );
        assert!(c.inlier_fraction > 0.9 && c.rmse < 1e-9, "{c:?}");
    }

    #[test]
    fn a_batch_equals_one_run_per_pose() {
        let (mp, mn) = three_boxes(3000, 12);
        let (sp, sn) = three_boxes(5000, 13);
        let (sp, sn) = transform_cloud(&truth(), &sp, &sn, 0.0, 14);
        let scene = SceneIndex::new(&sp, &sn).unwrap();
        let starts = [
            perturbed(),
            truth(),
            mul(&pose([1.0, 0.0, 0.0], 3.0, [0.0; 3]), &truth()),
        ];
        let batch = scene.icp_batch(&mp, &mn, &starts, &options()).unwrap();
        for (start, out) in starts.iter().zip(&batch) {
            assert_eq!(*out, scene.icp(&mp, &mn, *start, &options()).unwrap());
        }
        let mut bad = truth();
        bad[3][3] = 2.0;
        assert!(scene
            .icp_batch(&mp, &mn, &[truth(), bad], &options())
            .is_err());
    }

    #[test]
    fn far_start_finds_nothing_and_reports_it() {
        let (mp, mn) = three_boxes(2000, 10);
        let scene = SceneIndex::new(&mp, &mn).unwrap();
        let far = pose([0.0, 0.0, 1.0], 0.0, [1.0, 0.0, 0.0]);
        let out = scene.icp(&mp, &mn, far, &IcpOptions::default()).unwrap();
        assert_eq!(out.iterations, 0);
        assert_eq!(out.inlier_fraction, 0.0);
        assert!(out.rmse.is_infinite());
        assert_eq!(out.transform, far);
    }

    #[test]
    fn degenerate_plane_does_not_blow_up() {
        // A plane constrains only 3 of the 6 degrees of freedom.
        let points: Vec<[f64; 3]> = (0..400)
            .map(|i| [(i % 20) as f64 * 0.005, (i / 20) as f64 * 0.005, 0.0])
            .collect();
        let normals = vec![[0.0, 0.0, 1.0]; points.len()];
        let scene = SceneIndex::new(&points, &normals).unwrap();
        let init = pose([1.0, 0.0, 0.0], 2.0, [0.0, 0.0, 0.003]);
        let out = scene
            .icp(&points, &normals, init, &IcpOptions::default())
            .unwrap();
        assert!(out.transform.iter().flatten().all(|v| v.is_finite()));
        assert!(out.rmse < 1e-6, "{out:?}");
        let (dt, _) = pose_error(&out.transform, &compose(&rodrigues([0.0; 3]), [0.0; 3]));
        assert!(dt < 0.01, "{out:?}");
    }

    #[test]
    fn rejects_bad_input() {
        let (p, n) = three_boxes(500, 11);
        let scene = SceneIndex::new(&p, &n).unwrap();
        let id = pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]);
        let opts = IcpOptions::default();
        assert!(matches!(
            SceneIndex::new(&[], &[]),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            SceneIndex::new(&p, &n[1..]),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        let mut bad = p.clone();
        bad[3][1] = f64::NAN;
        assert!(matches!(
            SceneIndex::new(&bad, &n),
            Err(SpectralError::NonFinite { index: 3, .. })
        ));
        let mut zero = n.clone();
        zero[2] = [0.0; 3];
        assert!(matches!(
            SceneIndex::new(&p, &zero),
            Err(SpectralError::ZeroNormal { index: 2, .. })
        ));
        assert!(matches!(
            scene.icp(&[], &[], id, &opts),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            scene.icp(&p, &n[..10], id, &opts),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            scene.icp(&bad, &n, id, &opts),
            Err(SpectralError::NonFinite { .. })
        ));
        let mut scaled = id;
        scaled[0][0] = 2.0;
        assert!(matches!(
            scene.icp(&p, &n, scaled, &opts),
            Err(SpectralError::OutOfRange {
                what: "initial",
                ..
            })
        ));
        let mut mirror = id;
        mirror[2][2] = -1.0;
        assert!(matches!(
            scene.icp(&p, &n, mirror, &opts),
            Err(SpectralError::OutOfRange {
                what: "initial",
                ..
            })
        ));
        let mut projective = id;
        projective[3][0] = 0.1;
        assert!(scene.icp(&p, &n, projective, &opts).is_err());
        let mut nan = id;
        nan[1][3] = f64::NAN;
        assert!(matches!(
            scene.icp(&p, &n, nan, &opts),
            Err(SpectralError::NonFinite { .. })
        ));
        for d in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let o = IcpOptions {
                max_correspondence_distance: d,
                ..opts
            };
            assert!(matches!(
                scene.icp(&p, &n, id, &o),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
        let small_tree = KdTree::build(&p[..10]).unwrap();
        assert!(matches!(
            icp_point_to_plane(&small_tree, &p, &n, &p, &n, id, &opts),
            Err(SpectralError::ShapeMismatch { .. })
        ));
    }
}

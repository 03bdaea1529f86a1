//! Point-to-plane ICP of the part of a model the cameras could have seen.
//!
//! In a heap, most of a posed model is hidden: behind itself, under its
//! neighbours. The scan holds nothing of those parts, so every pair they
//! make is with some other surface that happens to lie near and face the same
//! way, and enough such pairs pull a right pose away (a tuna can whose ADD-S
//! was 1.4 mm before refinement went 27 mm off). Here each start pose's
//! visible model points (facing a camera, not hidden by the model itself or by
//! a nearer scene surface: [`DepthMaps::visible`]) are found once, and only
//! they are refined. A start that sees fewer than [`MIN_SEEN_POINTS`] points
//! refines all of them, as plain ICP would.

use rayon::prelude::*;

use crate::error::Result;
use crate::icp::{validate_cloud, IcpOptions, IcpResult, SceneIndex};
use crate::rigid::{add, apply, rigid_parts, Transform};
use crate::visibility::{check_depth_tolerance, DepthMaps};

/// Fewer visible points than this do not constrain a pose reliably.
pub const MIN_SEEN_POINTS: usize = 20;

/// ICP of each of `initials` (`T_scene_model`) against `scene`, with the model
/// points `maps` say the cameras could see from that start, in parallel over
/// the poses. `depth_tolerance` (m) is the slack of the visibility test.
///
/// Errors: as [`SceneIndex::icp`], and a `depth_tolerance` that is not finite
/// and >= 0.
pub fn icp_seen_batch(
    scene: &SceneIndex,
    maps: &DepthMaps,
    model_points: &[[f64; 3]],
    model_normals: &[[f64; 3]],
    initials: &[Transform],
    depth_tolerance: f64,
    options: &IcpOptions,
) -> Result<Vec<IcpResult>> {
    let model_normals =
        validate_cloud(model_points, model_normals, "model_points", "model_normals")?;
    check_depth_tolerance(depth_tolerance)?;
    initials
        .par_iter()
        .map(|initial| {
            let (rotation, translation) = rigid_parts(initial, "initials")?;
            let posed: Vec<[f64; 3]> = model_points
                .iter()
                .map(|p| add(apply(&rotation, *p), translation))
                .collect();
            let turned: Vec<[f64; 3]> =
                model_normals.iter().map(|n| apply(&rotation, *n)).collect();
            let seen = maps.visible(&posed, &turned, depth_tolerance);
            if seen.iter().filter(|&&s| s).count() < MIN_SEEN_POINTS {
                return scene.icp(model_points, &model_normals, *initial, options);
            }
            let (points, normals): (Vec<[f64; 3]>, Vec<[f64; 3]>) = model_points
                .iter()
                .zip(&model_normals)
                .zip(&seen)
                .filter(|(_, &s)| s)
                .map(|((p, n), _)| (*p, *n))
                .unzip();
            scene.icp(&points, &normals, *initial, options)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::box_surface;
    use crate::visibility::Camera;

    const IDENTITY: Transform = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];

    /// What a camera above the box sees of it (the top and the face towards
    /// the camera), and a neighbour's face 6 mm beyond the box's hidden far
    /// side, facing the same way as that side.
    /// Scene points and normals, then the model's.
    type Clouds = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 3]>);

    fn scene_and_model() -> Clouds {
        let (lo, hi) = ([-0.04, -0.03, 0.0], [0.04, 0.03, 0.05]);
        let (model, model_normals) = box_surface(lo, hi, 6000, 1);
        let (mut scene, mut normals) = (Vec::new(), Vec::new());
        for (p, n) in model.iter().zip(&model_normals) {
            // Top (+z) and front (-y) faces only.
            if n[2] > 0.5 || n[1] < -0.5 {
                scene.push(*p);
                normals.push(*n);
            }
        }
        let (far, far_normals) = box_surface([-0.06, 0.036, 0.0], [0.06, 0.037, 0.045], 3000, 2);
        for (p, n) in far.iter().zip(&far_normals) {
            if n[1] > 0.5 {
                scene.push(*p);
                normals.push(*n);
            }
        }
        (scene, normals, model, model_normals)
    }

    /// ICP on the seen points from one start, with a 4 mm depth slack.
    fn seen_from(
        index: &SceneIndex,
        maps: &DepthMaps,
        model: &[[f64; 3]],
        model_normals: &[[f64; 3]],
        start: Transform,
        options: &IcpOptions,
    ) -> IcpResult {
        let mut runs =
            icp_seen_batch(index, maps, model, model_normals, &[start], 0.004, options).unwrap();
        runs.remove(0)
    }

    #[test]
    fn hidden_model_points_do_not_pull_the_pose_to_a_neighbour() {
        let (scene, normals, model, model_normals) = scene_and_model();
        let index = SceneIndex::new(&scene, &normals).unwrap();
        // In front of the box and above it, looking down at it.
        let camera = Camera::Position([0.0, -0.5, 0.5]);
        let maps = DepthMaps::new(&scene, &[camera], 0.002).unwrap();
        let mut start = IDENTITY;
        start[1][3] = 0.003;
        let options = IcpOptions {
            max_iterations: 30,
            max_correspondence_distance: 0.012,
            ..IcpOptions::default()
        };
        let all = index.icp(&model, &model_normals, start, &options).unwrap();
        let seen = seen_from(&index, &maps, &model, &model_normals, start, &options);
        // The far side's pairs with the neighbour hold plain ICP off the front face.
        assert!(
            all.transform[1][3] > 0.001,
            "plain ICP: {:?}",
            all.transform
        );
        assert!(seen.transform[1][3].abs() < 0.0005, "{:?}", seen.transform);
        assert!(seen.transform[0][3].abs() < 0.0005 && seen.transform[2][3].abs() < 0.0005);
    }

    #[test]
    fn a_start_that_sees_too_little_refines_every_point() {
        let (scene, normals, model, model_normals) = scene_and_model();
        let index = SceneIndex::new(&scene, &normals).unwrap();
        // Above the scene, looking up and away from it: no model point is in view.
        let away = Camera::Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            origin: [0.0, 0.0, 2.0],
            tan_half_fov: [0.5, 0.5],
        };
        let maps = DepthMaps::new(&scene, &[away], 0.002).unwrap();
        let options = IcpOptions::default();
        let mut start = IDENTITY;
        start[1][3] = 0.003;
        let all = index.icp(&model, &model_normals, start, &options).unwrap();
        let seen = seen_from(&index, &maps, &model, &model_normals, start, &options);
        assert_eq!(seen.transform, all.transform);
    }

    #[test]
    fn rejects_bad_input() {
        let (scene, normals, model, model_normals) = scene_and_model();
        let index = SceneIndex::new(&scene, &normals).unwrap();
        let maps = DepthMaps::new(&scene, &[Camera::Position([0.0, -0.5, 0.5])], 0.002).unwrap();
        let start = IDENTITY;
        let options = IcpOptions::default();
        let bad_tolerance = icp_seen_batch(
            &index,
            &maps,
            &model,
            &model_normals,
            &[start],
            f64::NAN,
            &options,
        );
        assert!(bad_tolerance.is_err());
        let mut sheared = start;
        sheared[0][1] = 0.5;
        assert!(icp_seen_batch(
            &index,
            &maps,
            &model,
            &model_normals,
            &[sheared],
            0.004,
            &options
        )
        .is_err());
        assert!(icp_seen_batch(&index, &maps, &model, &[], &[start], 0.004, &options).is_err());
    }
}

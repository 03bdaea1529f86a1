//! The planner on analytic shapes: a box is grasped across opposite faces,
//! every grasp it returns is collision-free by the brute-force check, and the
//! same input gives the same grasps; obstacle points block the hand like
//! other objects but are never contacts.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::grasp::grasp_collision::{check_grasp, CollisionModel, PointKind, TablePlane};
use spectral_core::grasp::{plan_grasps, plan_grasps_among, GraspOptions, ParallelJawGripper};

/// The points of a cloud resting on the table at z = 0 that a scan could see
/// (more than 3 mm above it), with their normals.
fn above_table(cloud: (Vec<[f64; 3]>, Vec<[f64; 3]>)) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    cloud
        .0
        .into_iter()
        .zip(cloud.1)
        .filter(|(p, _)| p[2] > 0.003)
        .unzip()
}

/// Points spread uniformly over the surface of an axis-aligned box centred at
/// `centre`, with outward normals.
fn box_surface(
    half: [f64; 3],
    centre: [f64; 3],
    count: usize,
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let areas = [half[1] * half[2], half[0] * half[2], half[0] * half[1]];
    let total: f64 = areas.iter().sum();
    let mut points = Vec::with_capacity(count);
    let mut normals = Vec::with_capacity(count);
    for _ in 0..count {
        let pick = rng.gen_range(0.0..total);
        let axis = if pick < areas[0] {
            0
        } else if pick < areas[0] + areas[1] {
            1
        } else {
            2
        };
        let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        let mut p = [0.0; 3];
        let mut n = [0.0; 3];
        for i in 0..3 {
            p[i] = if i == axis {
                sign * half[i]
            } else {
                rng.gen_range(-half[i]..half[i])
            };
        }
        n[axis] = sign;
        points.push([p[0] + centre[0], p[1] + centre[1], p[2] + centre[2]]);
        normals.push(n);
    }
    (points, normals)
}

#[test]
fn a_box_is_grasped_across_opposite_faces_and_nothing_returned_collides() {
    let (points, normals) = box_surface([0.02, 0.0275, 0.05], [0.0, 0.0, 0.05], 5000, 1);
    // A neighbour box beside the +y face, and the table under both.
    let (other, _) = box_surface([0.025, 0.025, 0.06], [0.0, 0.08, 0.06], 4000, 2);
    let scene: Vec<[f64; 3]> = points.iter().chain(other.iter()).copied().collect();
    let table = TablePlane::new([0.0, 0.0, 1.0], 0.0).unwrap();
    let options = GraspOptions {
        table: Some(table),
        ..Default::default()
    };
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps(&points, &normals, Some(&scene), &gripper, &options).unwrap();
    assert!(plan.grasps.len() > 50, "{:?}", plan.stats);
    assert!(plan.reason.is_none());
    let model = CollisionModel {
        gripper,
        contact_tolerance: options.contact_tolerance,
        pregrasp_margin: options.pregrasp_margin,
        min_pregrasp_margin: options.min_pregrasp_margin,
        approach_distance: options.approach_distance,
        foreign_clearance: options.foreign_clearance,
        occluded_clearance: options.occluded_clearance,
        table: Some(table),
    };
    let foreign: Vec<PointKind> = (0..scene.len())
        .map(|i| {
            if i >= points.len() {
                PointKind::Foreign
            } else {
                PointKind::Object
            }
        })
        .collect();
    for pair in plan.grasps.windows(2) {
        assert!(pair[0].score >= pair[1].score);
    }
    for g in &plan.grasps {
        // Across the 0.04 or the 0.055 face pair (0.10 is wider than the jaws open).
        assert!(
            (g.width - 0.04).abs() < 0.002 || (g.width - 0.055).abs() < 0.002,
            "{}",
            g.width
        );
        assert!((0.0..=1.0).contains(&g.score));
        let d: f64 = (0..3).map(|i| g.normals[0][i] * g.axes[1][i]).sum();
        assert!(d > 0.85, "{d}");
        let report = check_grasp(&model, &scene, Some(&foreign), &g.axes, g.tcp, g.width);
        assert!(!report.any(), "{report:?}");
    }
    // The neighbour blocks some grasps the box alone allows.
    let alone = plan_grasps(&points, &normals, None, &gripper, &options).unwrap();
    assert!(alone.grasps.len() > plan.grasps.len());
    let again = plan_grasps(&points, &normals, Some(&scene), &gripper, &options).unwrap();
    assert_eq!(again.grasps, plan.grasps);
}

#[test]
fn a_flat_face_outranks_a_rounded_edge() {
    // A slab 0.03 thick: the flat faces give the best grasps; grasps whose
    // contacts sit on the slab's rim edges score lower.
    let (points, normals) = box_surface([0.05, 0.015, 0.05], [0.0; 3], 8000, 3);
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps(&points, &normals, None, &gripper, &GraspOptions::default()).unwrap();
    let margin = |p: &[f64; 3]| (0.05 - p[0].abs()).min(0.05 - p[2].abs());
    let (mut inner, mut edge) = (Vec::new(), Vec::new());
    for g in plan
        .grasps
        .iter()
        .filter(|g| (g.width - 0.03).abs() < 0.002)
    {
        let m = margin(&g.contacts[0]).min(margin(&g.contacts[1]));
        if m > 0.012 {
            inner.push(g.score);
        } else if m < 0.003 {
            edge.push(g.score);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(!inner.is_empty() && !edge.is_empty());
    assert!(
        mean(&inner) > mean(&edge) + 0.2,
        "{} vs {}",
        mean(&inner),
        mean(&edge)
    );
}

#[test]
fn impossible_requests_give_a_reason_or_an_error() {
    let (points, normals) = box_surface([0.1, 0.1, 0.1], [0.0; 3], 3000, 4);
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps(&points, &normals, None, &gripper, &GraspOptions::default()).unwrap();
    assert!(plan.grasps.is_empty());
    assert!(plan.reason.unwrap().contains("wider than the gripper"));
    assert!(plan_grasps(&[], &[], None, &gripper, &GraspOptions::default()).is_err());
    let zero = vec![[0.0; 3]; points.len()];
    assert!(plan_grasps(&points, &zero, None, &gripper, &GraspOptions::default()).is_err());
    let bad = GraspOptions {
        friction: -1.0,
        ..Default::default()
    };
    assert!(plan_grasps(&points, &normals, None, &gripper, &bad).is_err());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let nan: Vec<[f64; 3]> = (0..10)
        .map(|i| {
            if i == 3 {
                [f64::NAN, 0.0, 0.0]
            } else {
                [rng.gen(), rng.gen(), rng.gen()]
            }
        })
        .collect();
    assert!(plan_grasps(
        &nan,
        &normals[..10],
        None,
        &gripper,
        &GraspOptions::default()
    )
    .is_err());
}

#[test]
fn a_long_bar_on_the_table_is_grasped_from_above_near_its_middle() {
    // 0.24 long, 0.03 square section, lying along x on the table: every
    // cross-section has the same surface, only the lever arm of the weight
    // and the approach tell the grasps apart.
    let (points, normals) = above_table(box_surface(
        [0.12, 0.015, 0.015],
        [0.0, 0.0, 0.015],
        8000,
        4,
    ));
    let options = GraspOptions {
        table: Some(TablePlane::new([0.0, 0.0, 1.0], 0.0).unwrap()),
        ..Default::default()
    };
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps(&points, &normals, None, &gripper, &options).unwrap();
    assert!(!plan.grasps.is_empty(), "{:?}", plan.stats);
    let best = &plan.grasps[0];
    // Within about a pad width of the middle of the 24 cm bar.
    assert!(best.tcp[0].abs() < 0.025, "{:?}", best.tcp);
    assert!(best.axes[2][2] < -0.9, "{:?}", best.axes);
    // Without the stability terms the lever arm does not count.
    let flat = GraspOptions {
        com_sigma: f64::INFINITY,
        approach_weight: 0.0,
        centring_weight: 0.0,
        ..options.clone()
    };
    let plain = plan_grasps(&points, &normals, None, &gripper, &flat).unwrap();
    let mean_arm = |p: &spectral_core::grasp::GraspPlan| {
        p.grasps[..10].iter().map(|g| g.tcp[0].abs()).sum::<f64>() / 10.0
    };
    assert!(
        mean_arm(&plan) < mean_arm(&plain),
        "{} vs {}",
        mean_arm(&plan),
        mean_arm(&plain)
    );
}

#[test]
fn obstacle_points_block_the_hand_and_are_never_contacts() {
    let (points, normals) = box_surface([0.02, 0.0275, 0.05], [0.0, 0.0, 0.05], 5000, 1);
    let table = TablePlane::new([0.0, 0.0, 1.0], 0.0).unwrap();
    let options = GraspOptions {
        table: Some(table),
        ..Default::default()
    };
    let gripper = ParallelJawGripper::pg70();
    let free = plan_grasps(&points, &normals, Some(&points), &gripper, &options).unwrap();
    // A slab of obstacle points 2 mm off the +y face, over its whole height:
    // any finger on that face, and anything approaching through it, collides.
    let mut wall = Vec::new();
    for i in 0..=20 {
        for k in 0..=25 {
            wall.push([-0.025 + 0.0025 * i as f64, 0.0295, 0.004 * k as f64]);
        }
    }
    let among = |obstacles: &[[f64; 3]]| {
        plan_grasps_among(
            &points,
            &normals,
            Some(&points),
            obstacles,
            &gripper,
            &options,
        )
        .unwrap()
    };
    let blocked = among(&wall);
    assert!(!blocked.grasps.is_empty(), "{:?}", blocked.stats);
    assert!(blocked.grasps.len() < free.grasps.len());
    let model = CollisionModel {
        gripper,
        contact_tolerance: options.contact_tolerance,
        pregrasp_margin: options.pregrasp_margin,
        min_pregrasp_margin: options.min_pregrasp_margin,
        approach_distance: options.approach_distance,
        foreign_clearance: options.foreign_clearance,
        occluded_clearance: options.occluded_clearance,
        table: Some(table),
    };
    // The wall is unseen space: the fingers keep the occluded clearance from it.
    let unseen = vec![PointKind::Occluded; wall.len()];
    let hits = |g: &spectral_core::grasp::Grasp| {
        check_grasp(&model, &wall, Some(&unseen), &g.axes, g.tcp, g.width).any()
    };
    assert!(free.grasps.iter().any(hits));
    for g in &blocked.grasps {
        assert!(!hits(g));
        // Contacts lie on the box, not on the wall 2 mm beyond its face.
        for c in &g.contacts {
            assert!(c[1] < 0.028, "{c:?}");
        }
    }
    // No obstacle: the same grasps as without the argument.
    assert_eq!(among(&[]).grasps, free.grasps);
    assert!(plan_grasps_among(
        &points,
        &normals,
        None,
        &[[f64::NAN; 3]],
        &gripper,
        &options
    )
    .is_err());
}

#[test]
fn an_object_nearly_as_wide_as_the_opening_is_grasped_with_the_least_margin() {
    // 64 mm across x, 100 mm across y, standing on the table: only x fits the
    // 70 mm opening, with 3 mm on each side (less than the 10 mm pre-grasp margin).
    let (points, normals) =
        above_table(box_surface([0.032, 0.05, 0.05], [0.0, 0.0, 0.05], 8000, 6));
    let gripper = ParallelJawGripper::pg70();
    let options = GraspOptions {
        table: Some(TablePlane::new([0.0, 0.0, 1.0], 0.0).unwrap()),
        ..Default::default()
    };
    let plan = plan_grasps(&points, &normals, None, &gripper, &options).unwrap();
    assert!(!plan.grasps.is_empty(), "{:?}", plan.reason);
    for g in &plan.grasps {
        assert!(g.width > 0.063 && g.width <= 0.066 + 1e-9, "{}", g.width);
        assert!(g.axes[1][0].abs() > 0.99, "closing along x: {:?}", g.axes);
    }
    // Asking for 4 mm of room on each side leaves none.
    let roomy = GraspOptions {
        min_pregrasp_margin: 0.004,
        ..options
    };
    let plan = plan_grasps(&points, &normals, None, &gripper, &roomy).unwrap();
    assert!(plan.grasps.is_empty());
    assert!(plan.reason.unwrap().contains("up to 0.062 m"));
    // The least margin cannot exceed the margin.
    let wrong = GraspOptions {
        min_pregrasp_margin: 0.02,
        ..roomy
    };
    assert!(plan_grasps(&points, &normals, None, &gripper, &wrong).is_err());
}

/// Points spread uniformly over a thin-walled tube lying along x at height
/// `axis_z` (outer radius `r`, wall `wall`, length `length`), with the
/// normals of both walls pointing out of the material.
fn lying_tube(
    r: f64,
    wall: f64,
    length: f64,
    axis_z: f64,
    count: usize,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for _ in 0..count {
        let inner = rng.gen_bool(0.5);
        let radius = if inner { r - wall } else { r };
        let t = rng.gen_range(0.0..std::f64::consts::TAU);
        let x = rng.gen_range(-0.5 * length..0.5 * length);
        let (s, c) = t.sin_cos();
        points.push([x, radius * c, axis_z + radius * s]);
        let out = if inner { -1.0 } else { 1.0 };
        normals.push([0.0, out * c, out * s]);
    }
    (points, normals)
}

#[test]
fn the_top_of_a_lying_tube_is_pinched_with_the_jaws_closing_vertically() {
    // The wall at the top faces straight up and down, along the pole of the
    // normals' sphere grid, where the grid's cells are smallest.
    let (points, normals) = lying_tube(0.05, 0.003, 0.15, 0.06, 8000);
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps(&points, &normals, None, &gripper, &GraspOptions::default()).unwrap();
    let vertical: Vec<_> = plan
        .grasps
        .iter()
        .filter(|g| g.axes[1][2].abs() > 0.98)
        .collect();
    assert!(!vertical.is_empty(), "{:?}", plan.stats);
    for g in &vertical {
        // Across the wall at the top or the bottom of the tube.
        assert!(g.width < 0.01, "{}", g.width);
        assert!((g.tcp[2] - 0.06).abs() > 0.04, "{:?}", g.tcp);
    }
    // Level closing axes are found as before: across the wall at the sides.
    assert!(plan.grasps.iter().any(|g| g.axes[1][1].abs() > 0.98));
}

#[test]
fn seeds_that_settle_nowhere_are_not_reported_as_collisions() {
    // Obstacle points 0.5 mm off every face: each pad closing on the box
    // meets them first, so no seed settles into a candidate.
    let (points, normals) = box_surface([0.02, 0.0275, 0.05], [0.0, 0.0, 0.05], 3000, 2);
    let shell: Vec<[f64; 3]> = points
        .iter()
        .zip(&normals)
        .map(|(p, n)| [0, 1, 2].map(|i| p[i] + 0.0005 * n[i]))
        .collect();
    let gripper = ParallelJawGripper::pg70();
    let plan = plan_grasps_among(
        &points,
        &normals,
        Some(&points),
        &shell,
        &gripper,
        &GraspOptions::default(),
    )
    .unwrap();
    assert!(plan.grasps.is_empty());
    assert!(plan.stats.contact_pairs > 0 && plan.stats.candidates == 0);
    let reason = plan.reason.unwrap();
    assert!(reason.contains("no wrist pose settled"), "{reason}");
    assert!(!reason.contains("collide"), "{reason}");
}

#[test]
fn one_slide_per_seed_gives_the_deepest_poses() {
    let (points, normals) = box_surface([0.02, 0.0275, 0.05], [0.0, 0.0, 0.05], 5000, 5);
    let gripper = ParallelJawGripper::pg70();
    let options = GraspOptions {
        max_slides: 1,
        ..Default::default()
    };
    let plan = plan_grasps(&points, &normals, None, &gripper, &options).unwrap();
    assert!(plan.grasps.len() > 10, "{:?} {:?}", plan.stats, plan.reason);
    for g in &plan.grasps {
        assert!(g.tcp.iter().all(|c| c.is_finite()));
    }
}

#[test]
fn a_slab_is_pinched_across_its_faces_at_the_pole_of_the_normal_grid() {
    // A slab 10 x 10 x 3 cm, level, wider than the jaws open every way but its
    // thickness: its top and bottom normals lie at the grid's poles, exactly
    // (a model's) or tilted by up to 3 degrees (a scan's), scattered over the
    // columns of the polar rows.
    let (points, exact) = box_surface([0.05, 0.05, 0.015], [0.0; 3], 8000, 3);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let tilt = 3f64.to_radians();
    let tilted: Vec<[f64; 3]> = exact
        .iter()
        .map(|n| {
            let t = [0, 1, 2].map(|i| n[i] + tilt * rng.gen_range(-0.7..0.7));
            let l = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            t.map(|v| v / l)
        })
        .collect();
    let faces = points.iter().filter(|p| p[2].abs() > 0.0149).count();
    for normals in [&exact, &tilted] {
        let plan = plan_grasps(
            &points,
            normals,
            None,
            &ParallelJawGripper::pg70(),
            &GraspOptions::default(),
        )
        .unwrap();
        // The top points find their partners below, whatever columns they fell in.
        assert!(plan.stats.contact_pairs > faces / 2, "{:?}", plan.stats);
        assert!(plan.grasps.len() > 100, "{:?}", plan.stats);
        for g in &plan.grasps {
            assert!(
                g.axes[1][2].abs() > 0.99 && (g.width - 0.03).abs() < 0.002,
                "{g:?}"
            );
        }
    }
}

//! The hand-frame collision grid agrees with the brute-force point-in-box
//! reference on random scenes and random grasps.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::grasp::grasp_candidates::orientations_about;
use spectral_core::grasp::grasp_collision::{
    check_grasp, CollisionModel, HandFrameGrid, PointKind, TablePlane,
};
use spectral_core::grasp::vec3::{normalize, to_frame};
use spectral_core::grasp::ParallelJawGripper;

fn model(table: Option<TablePlane>) -> CollisionModel {
    CollisionModel {
        gripper: ParallelJawGripper::pg70(),
        contact_tolerance: 0.001,
        pregrasp_margin: 0.01,
        min_pregrasp_margin: 0.002,
        approach_distance: 0.1,
        foreign_clearance: 0.002,
        occluded_clearance: 0.0045,
        table,
    }
}

/// Every `every`-th point (from `phase`) another object's, the next one unseen space.
fn kinds_of(count: usize, every: usize, phase: usize) -> Vec<PointKind> {
    (0..count)
        .map(|i| match (i + every - phase) % every {
            0 => PointKind::Foreign,
            1 => PointKind::Occluded,
            _ => PointKind::Object,
        })
        .collect()
}

#[test]
fn grid_agrees_with_brute_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let model = model(None);
    let mut grid = HandFrameGrid::new(0.004);
    let (mut hits, mut total) = (0, 0);
    for trial in 0..40 {
        // Clustered points: a blob of 3000 within 0.15 m, some of them foreign or unseen.
        let scene: Vec<[f64; 3]> = (0..3000)
            .map(|_| [0, 1, 2].map(|_| rng.gen_range(-0.08..0.08)))
            .collect();
        let foreign = kinds_of(scene.len(), 7, trial % 7);
        let axis = normalize([
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ]);
        for axes in orientations_about(axis, 3) {
            grid.rebuild(&scene, &foreign, &axes, HandFrameGrid::everything());
            for _ in 0..30 {
                let tcp = [0, 1, 2].map(|_| rng.gen_range(-0.15..0.15));
                let width = rng.gen_range(0.0..0.068);
                let reference = check_grasp(&model, &scene, Some(&foreign), &axes, tcp, width);
                let regions = model.regions(width);
                let tcp_hand = to_frame(&axes, tcp);
                let fast = grid.first_collision(&regions, tcp_hand, true);
                let reference_any = reference.palm
                    || reference.fingers[0]
                    || reference.fingers[1]
                    || reference.foreign_between_pads;
                assert_eq!(fast.is_some(), reference_any, "{reference:?} vs {fast:?}");
                hits += reference_any as usize;
                total += 1;
            }
        }
    }
    // Both outcomes occur often enough for the agreement to mean something.
    assert!(
        hits > total / 10 && hits < total * 9 / 10,
        "{hits} of {total}"
    );
}

#[test]
fn table_blocks_grasps_below_it() {
    let table = TablePlane::new([0.0, 0.0, 1.0], 0.0).unwrap();
    let model = model(Some(table));
    // Approach straight down (hand z = world -z), closing along world y.
    let axes = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
    // TCP 5 cm above the table: the fingertips reach down to 2 cm above it.
    assert!(model.clear_of_table(&axes, [0.0, 0.0, 0.05], 0.03));
    // TCP 2 cm above: the fingertips would be 1 cm into the table.
    assert!(!model.clear_of_table(&axes, [0.0, 0.0, 0.02], 0.03));
    // Approaching from below the table top: the pre-grasp pose is inside it.
    let up = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(!model.clear_of_table(&up, [0.0, 0.0, 0.15], 0.03));
    assert!(model.clear_of_table(&up, [0.0, 0.0, 0.35], 0.03));
}

#[test]
fn mirrored_grid_answers_for_the_turned_hand() {
    // A grid binned in one hand frame, asked mirrored, answers exactly as a
    // grid binned in the frame turned by pi about the closing axis.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let model = model(None);
    let (mut direct, mut mirrored) = (HandFrameGrid::new(0.004), HandFrameGrid::new(0.004));
    let (mut found, mut patch_a, mut patch_b) = (0, Vec::new(), Vec::new());
    for trial in 0..20 {
        let scene: Vec<[f64; 3]> = (0..2000)
            .map(|_| [0, 1, 2].map(|_| rng.gen_range(-0.06..0.06)))
            .collect();
        let foreign = kinds_of(scene.len(), 5, trial % 5);
        let axis = normalize([
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ]);
        for axes in orientations_about(axis, 2) {
            let turned = [axes[0].map(|v| -v), axes[1], axes[2].map(|v| -v)];
            mirrored.rebuild(&scene, &foreign, &axes, HandFrameGrid::everything());
            mirrored.set_mirrored(true);
            direct.rebuild(&scene, &foreign, &turned, HandFrameGrid::everything());
            for _ in 0..30 {
                let tcp = [0, 1, 2].map(|_| rng.gen_range(-0.1..0.1));
                let width = rng.gen_range(0.0..0.068);
                let tcp_hand = to_frame(&turned, tcp);
                let regions = model.regions(width);
                let reference = check_grasp(&model, &scene, Some(&foreign), &turned, tcp, width);
                let fast = mirrored.first_collision(&regions, tcp_hand, true);
                assert_eq!(fast, direct.first_collision(&regions, tcp_hand, true));
                assert_eq!(fast.is_some(), reference.any() && !reference.table);
                let [x, y, z] = tcp_hand;
                let (lo, hi) = ([x - 0.03, y - 0.04], [x + 0.02, y + 0.05]);
                assert_eq!(
                    mirrored.nearest_z(lo, hi, z - 0.05),
                    direct.nearest_z(lo, hi, z - 0.05)
                );
                let column = spectral_core::grasp::gripper::HandBox {
                    lo: [x - 0.01, y - 0.03, z - 0.03],
                    hi: [x + 0.01, y + 0.03, z + 0.03],
                };
                for largest in [false, true] {
                    let (m, d) = (
                        mirrored.pad_contact(&column, largest, 0.002, &mut patch_a),
                        direct.pad_contact(&column, largest, 0.002, &mut patch_b),
                    );
                    assert_eq!(m.map(|(q, _)| q[1]), d.map(|(q, _)| q[1]));
                    found += m.is_some() as usize;
                    patch_a.sort_by_key(|&(_, i)| i);
                    patch_b.sort_by_key(|&(_, i)| i);
                    assert_eq!(patch_a, patch_b);
                }
            }
        }
    }
    assert!(found > 100, "{found}");
}

#[test]
fn fingers_keep_each_kind_of_point_at_its_own_clearance() {
    let model = model(None);
    let clearance = |kind: PointKind| match kind {
        PointKind::Object => 0.0,
        PointKind::Foreign => model.foreign_clearance,
        PointKind::Occluded => model.occluded_clearance,
    };
    let axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let width = 0.03;
    let regions = model.regions(width);
    let mut grid = HandFrameGrid::new(0.004);
    for sign in [1.0, -1.0] {
        let f = regions.fingers[if sign > 0.0 { 0 } else { 1 }];
        let mid = [0.5 * (f.lo[0] + f.hi[0]), 0.5 * (f.lo[1] + f.hi[1]), 0.0];
        let outer = if sign > 0.0 { f.hi[1] } else { f.lo[1] };
        // Just past each face but the inner one (across, outwards, beyond the
        // tip), inside and outside each clearance.
        for gap in [0.001, 0.003, 0.005] {
            for q in [
                [f.hi[0] + gap, mid[1], 0.0],
                [f.lo[0] - gap, mid[1], 0.0],
                [0.0, outer + sign * gap, 0.0],
                [0.0, mid[1], f.hi[2] + gap],
            ] {
                for kind in [PointKind::Object, PointKind::Foreign, PointKind::Occluded] {
                    let scene = [q];
                    let kinds = [kind];
                    let reference =
                        check_grasp(&model, &scene, Some(&kinds), &axes, [0.0; 3], width);
                    grid.rebuild(&scene, &kinds, &axes, HandFrameGrid::everything());
                    let fast = grid.first_collision(&regions, [0.0; 3], true);
                    let expected = gap < clearance(kind);
                    assert_eq!(reference.any(), expected, "{q:?} {kind:?}");
                    assert_eq!(fast.is_some(), expected, "{q:?} {kind:?}");
                }
            }
        }
    }
}

#[test]
fn a_grid_binned_within_a_window_answers_as_the_whole_grid_inside_it() {
    use spectral_core::grasp::gripper::HandBox;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut whole, mut part) = (HandFrameGrid::new(0.004), HandFrameGrid::new(0.004));
    let (mut found, mut total) = (0, 0);
    for _ in 0..10 {
        let scene: Vec<[f64; 3]> = (0..3000)
            .map(|_| [0, 1, 2].map(|_| rng.gen_range(-0.08..0.08)))
            .collect();
        let axes = orientations_about(normalize([0.3, -0.5, 0.8]), 5)[rng.gen_range(0..5)];
        let lo: [f64; 3] = [0, 1, 2].map(|_| rng.gen_range(-0.09..0.0));
        let hi: [f64; 3] = [0, 1, 2].map(|k| lo[k] + rng.gen_range(0.03..0.12));
        whole.rebuild(&scene, &[], &axes, HandFrameGrid::everything());
        part.rebuild(&scene, &[], &axes, (lo, hi));
        for _ in 0..100 {
            // A box inside the window.
            let a: [f64; 3] = [0, 1, 2].map(|k| rng.gen_range(lo[k]..hi[k]));
            let b: [f64; 3] = [0, 1, 2].map(|k| rng.gen_range(a[k]..=hi[k]));
            let query = HandBox { lo: a, hi: b };
            let (mut w, mut p) = (Vec::new(), Vec::new());
            for largest in [true, false] {
                // A patch that stays in the window.
                let depth = if largest { a[1] - lo[1] } else { hi[1] - b[1] }.min(0.004);
                let e_w = whole.pad_contact(&query, largest, depth, &mut w);
                let e_p = part.pad_contact(&query, largest, depth, &mut p);
                assert_eq!(e_w.map(|e| e.0[1]), e_p.map(|e| e.0[1]));
                w.sort_by_key(|e| e.1);
                p.sort_by_key(|e| e.1);
                assert_eq!(w, p);
                found += e_w.is_some() as usize;
                total += 1;
            }
            // The nearest point above a floor, where it lies in the window.
            let near_w = whole.nearest_z([a[0], a[1]], [b[0], b[1]], a[2]);
            let near_p = part.nearest_z([a[0], a[1]], [b[0], b[1]], a[2]);
            if near_w <= hi[2] {
                assert_eq!(near_w, near_p);
            } else {
                assert!(near_p > hi[2]);
            }
        }
    }
    assert!(found > total / 4 && found < total, "{found} of {total}");
}

#[test]
fn pad_contact_is_the_extreme_point_and_the_points_within_the_depth_of_it() {
    use spectral_core::grasp::gripper::HandBox;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut grid = HandFrameGrid::new(0.004);
    let (mut found, mut patches) = (0, 0);
    for _ in 0..10 {
        let scene: Vec<[f64; 3]> = (0..3000)
            .map(|_| [0, 1, 2].map(|_| rng.gen_range(-0.06..0.06)))
            .collect();
        let axes = orientations_about(normalize([-0.2, 0.7, 0.4]), 7)[rng.gen_range(0..7)];
        grid.rebuild(&scene, &[], &axes, HandFrameGrid::everything());
        let hand: Vec<[f64; 3]> = scene.iter().map(|&p| to_frame(&axes, p)).collect();
        let mut patch = Vec::new();
        for _ in 0..100 {
            let c: [f64; 3] = [0, 1, 2].map(|_| rng.gen_range(-0.06..0.06));
            let query = HandBox {
                lo: [c[0] - 0.01, c[1] - 0.03, c[2] - 0.03],
                hi: [c[0] + 0.01, c[1] + 0.03, c[2] + 0.03],
            };
            let depth = rng.gen_range(0.0005..0.006);
            for largest in [true, false] {
                let sign = if largest { 1.0 } else { -1.0 };
                let extreme = (0..hand.len())
                    .filter(|&i| query.contains(hand[i]))
                    .max_by(|&i, &j| (sign * hand[i][1]).total_cmp(&(sign * hand[j][1])));
                let got = grid.pad_contact(&query, largest, depth, &mut patch);
                assert_eq!(got.map(|g| g.1), extreme);
                let Some(e) = extreme else {
                    assert!(patch.is_empty());
                    continue;
                };
                found += 1;
                // The points over the footprint within the depth behind the contact.
                let y = hand[e][1];
                let (lo, hi) = if largest {
                    (y - depth, y)
                } else {
                    (y, y + depth)
                };
                let slab = HandBox {
                    lo: [query.lo[0], lo, query.lo[2]],
                    hi: [query.hi[0], hi, query.hi[2]],
                };
                let expected: Vec<usize> = (0..hand.len())
                    .filter(|&i| slab.contains(hand[i]))
                    .collect();
                let mut indices: Vec<usize> = patch.iter().map(|p| p.1).collect();
                indices.sort_unstable();
                assert_eq!(indices, expected);
                patches += (expected.len() > 1) as usize;
            }
        }
    }
    // Contacts are found and patches of several points occur often.
    assert!(
        found > 500 && patches > 100,
        "{found} contacts, {patches} patches"
    );
}

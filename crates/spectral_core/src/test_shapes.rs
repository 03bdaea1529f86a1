//! Shapes and transforms shared by the tests of the pose code (ICP,
//! scoring, visibility, regions).

use crate::rigid::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Three boxes (min corner, max corner) of different sizes joined into an
/// asymmetric shape, about 12 x 9 x 7 cm.
const BOXES: [([f64; 3], [f64; 3]); 3] = [
    ([-0.06, -0.03, -0.02], [0.04, 0.03, 0.02]),
    ([0.0, 0.03, -0.02], [0.04, 0.06, 0.05]),
    ([-0.06, -0.03, 0.02], [-0.03, 0.0, 0.04]),
];

/// About `n` points sampled uniformly on the outer surface of the boxes,
/// with outward normals; points inside another box are dropped.
pub fn three_boxes(n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    boxes_surface(&BOXES, n, seed)
}

/// About `n` points sampled uniformly on the surface of the box with corners
/// `lo` and `hi`, with outward normals.
pub fn box_surface(
    lo: [f64; 3],
    hi: [f64; 3],
    n: usize,
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    boxes_surface(&[(lo, hi)], n, seed)
}

/// About `n` points on the outer surface of the union of `boxes`.
fn boxes_surface(
    boxes: &[([f64; 3], [f64; 3])],
    n: usize,
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut faces = Vec::new();
    for &(lo, hi) in boxes {
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let area = (hi[u] - lo[u]) * (hi[v] - lo[v]);
            faces.push((lo, hi, axis, -1.0, area));
            faces.push((lo, hi, axis, 1.0, area));
        }
    }
    let total: f64 = faces.iter().map(|f| f.4).sum();
    let (mut points, mut normals) = (Vec::new(), Vec::new());
    for (lo, hi, axis, sign, area) in faces {
        let count = (n as f64 * area / total).round() as usize;
        for _ in 0..count {
            let mut p = [0.0; 3];
            for a in 0..3 {
                p[a] = rng.gen_range(lo[a]..hi[a]);
            }
            p[axis] = if sign > 0.0 { hi[axis] } else { lo[axis] };
            let inside_other = boxes
                .iter()
                .any(|(l, h)| (0..3).all(|a| p[a] > l[a] + 1e-12 && p[a] < h[a] - 1e-12));
            let on_shared_face = boxes
                .iter()
                .filter(|(l, h)| (l, h) != (&lo, &hi))
                .any(|(l, h)| (0..3).all(|a| p[a] >= l[a] - 1e-12 && p[a] <= h[a] + 1e-12));
            if inside_other || on_shared_face {
                continue;
            }
            let mut normal = [0.0; 3];
            normal[axis] = sign;
            points.push(p);
            normals.push(normal);
        }
    }
    (points, normals)
}

/// `T` applied to points and normals, with Gaussian-ish noise of standard
/// deviation `sigma` on the points.
pub fn transform_cloud(
    t: &Transform,
    points: &[[f64; 3]],
    normals: &[[f64; 3]],
    sigma: f64,
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let (r, tr) = rigid_parts(t, "t").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = || -> f64 {
        // Sum of 12 uniforms: mean 6, variance 1.
        (0..12).map(|_| rng.gen::<f64>()).sum::<f64>() - 6.0
    };
    let p = points
        .iter()
        .map(|p| {
            let q = add(apply(&r, *p), tr);
            [
                q[0] + sigma * gauss(),
                q[1] + sigma * gauss(),
                q[2] + sigma * gauss(),
            ]
        })
        .collect();
    let n = normals.iter().map(|n| apply(&r, *n)).collect();
    (p, n)
}

/// `a * b` of rigid transforms.
pub fn mul(a: &Transform, b: &Transform) -> Transform {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            c[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

/// Rotation by `degrees` about `axis` (normalised) then translation `t`.
pub fn pose(axis: [f64; 3], degrees: f64, t: [f64; 3]) -> Transform {
    let w = scale(axis, degrees.to_radians() / norm(axis));
    compose(&rodrigues(w), t)
}

/// (translation error in metres, rotation error in degrees) of `a` against `b`.
pub fn pose_error(a: &Transform, b: &Transform) -> (f64, f64) {
    let dt = norm([a[0][3] - b[0][3], a[1][3] - b[1][3], a[2][3] - b[2][3]]);
    let trace: f64 = (0..3)
        .map(|i| (0..3).map(|k| a[k][i] * b[k][i]).sum::<f64>())
        .sum();
    let angle = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    (dt, angle.to_degrees())
}

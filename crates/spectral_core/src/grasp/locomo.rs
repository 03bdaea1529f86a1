//! LoCoMo ranking (Adjigble et al. 2018): how well the surface under a finger
//! pad matches the pad, from their local contact moments.
//!
//! The zero-moment shift of a surface at a contact point `c` is the point
//! about which the surface within a ball of radius `r` around `c` has no
//! first moment, relative to `c`: the centroid of that patch minus `c`. A flat
//! patch that fills the ball has shift zero; an edge, a corner or a rim moves
//! it sideways, curvature away from the pad moves it into the object. The pad
//! has its own shift: zero at its centre, pulled inwards near its borders,
//! where the ball overhangs the pad. The contact probability is
//! `exp(-|s_object - s_pad|^2 / (2 (sigma r)^2))`, and a grasp's score is the
//! product over its fingers, in `[0, 1]`.

use std::sync::OnceLock;

use rayon::prelude::*;

use super::gripper::{pad_grid, ParallelJawGripper};
use super::vec3::{dot, sub, Vec3};
use crate::error::{Result, SpectralError};
use crate::kdtree::KdTree;

/// Zero-moment shift of the surface around each point `indices[i]` of a cloud
/// (world frame): the mean of `q - p` over the points `q` within `radius` of
/// `p` whose normals face the same side as `p`'s (so that the far wall of a
/// thin shell does not count).
pub fn surface_shifts(
    tree: &KdTree,
    points: &[Vec3],
    normals: &[Vec3],
    indices: &[usize],
    radius: f64,
) -> Vec<Vec3> {
    indices
        .par_iter()
        .map(|&i| surface_shift(tree, points, normals, i, radius))
        .collect()
}

/// The zero-moment shift of point `i` (see [`surface_shifts`]).
fn surface_shift(tree: &KdTree, points: &[Vec3], normals: &[Vec3], i: usize, radius: f64) -> Vec3 {
    let p = points[i];
    let n = normals[i];
    let mut sum = [0.0; 3];
    let mut count = 0usize;
    for nb in tree.within_radius(p, radius) {
        if dot(normals[nb.index], n) > 0.0 {
            let d = sub(points[nb.index], p);
            sum = [sum[0] + d[0], sum[1] + d[1], sum[2] + d[2]];
            count += 1;
        }
    }
    let c = count.max(1) as f64;
    [sum[0] / c, sum[1] / c, sum[2] / c]
}

/// The zero-moment shifts of a whole cloud, each computed on first use: the
/// planner reads them only at contact candidates, a small part of the cloud
/// for most objects. The values are those of [`surface_shifts`], whichever
/// thread asks first.
pub struct LazySurfaceShifts<'a> {
    tree: &'a KdTree,
    points: &'a [Vec3],
    normals: &'a [Vec3],
    radius: f64,
    values: Vec<OnceLock<Vec3>>,
}

impl<'a> LazySurfaceShifts<'a> {
    /// The shifts of every point of `points` (the cloud `tree` was built from).
    pub fn new(tree: &'a KdTree, points: &'a [Vec3], normals: &'a [Vec3], radius: f64) -> Self {
        Self {
            tree,
            points,
            normals,
            radius,
            values: (0..points.len()).map(|_| OnceLock::new()).collect(),
        }
    }

    /// The shift of point `i`.
    #[inline]
    pub fn get(&self, i: usize) -> Vec3 {
        *self.values[i]
            .get_or_init(|| surface_shift(self.tree, self.points, self.normals, i, self.radius))
    }
}

/// The zero-moment shift of a flat pad at each contact position on it,
/// tabulated from the pad's contact-surface samples.
#[derive(Debug, Clone)]
pub struct PadShifts {
    radius: f64,
    sigma: f64,
    half: [f64; 2],
    step: f64,
    nu: usize,
    nv: usize,
    /// `(du, dv)` at table node `(iu, iv)`, index `iv * nu + iu`.
    values: Vec<[f64; 2]>,
}

impl PadShifts {
    /// The table for `gripper`'s pads, ball radius `radius`, width `sigma` of the
    /// probability (a fraction of the radius).
    pub fn new(gripper: &ParallelJawGripper, radius: f64, sigma: f64) -> Result<Self> {
        if !(radius.is_finite() && radius > 0.0 && radius < 1.0) {
            return Err(SpectralError::OutOfRange {
                what: "LoCoMo radius",
                accepted: "a length in (0, 1) m".into(),
                got: radius.to_string(),
            });
        }
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "LoCoMo sigma",
                accepted: "a finite number > 0 (a fraction of the radius)".into(),
                got: sigma.to_string(),
            });
        }
        let (w, l) = (gripper.pad_width, gripper.pad_length);
        // The pad surface, sampled finely relative to the ball.
        let spacing = (radius / 8.0).min(w / 4.0);
        let (us, vs) = pad_grid(w, l, spacing);
        let step = (radius / 4.0).min(w / 8.0);
        let nu = (w / step).ceil() as usize + 1;
        let nv = (l / step).ceil() as usize + 1;
        let half = [0.5 * w, 0.5 * l];
        let r2 = radius * radius;
        let values = (0..nu * nv)
            .into_par_iter()
            .map(|node| {
                let u = (-half[0] + (node % nu) as f64 * step).min(half[0]);
                let v = (-half[1] + (node / nu) as f64 * step).min(half[1]);
                let (mut su, mut sv, mut count) = (0.0, 0.0, 0usize);
                for &pv in &vs {
                    let dv = pv - v;
                    if dv * dv > r2 {
                        continue;
                    }
                    for &pu in &us {
                        let du = pu - u;
                        if du * du + dv * dv <= r2 {
                            su += du;
                            sv += dv;
                            count += 1;
                        }
                    }
                }
                let c = count.max(1) as f64;
                [su / c, sv / c]
            })
            .collect();
        Ok(Self {
            radius,
            sigma,
            half,
            step,
            nu,
            nv,
            values,
        })
    }

    /// The pad's shift `(du, dv)` (along hand `x`, `z`) at contact position
    /// `(u, v)` on the pad (relative to its centre; clamped to the pad).
    pub fn at(&self, u: f64, v: f64) -> [f64; 2] {
        let iu = (((u + self.half[0]) / self.step).round().max(0.0) as usize).min(self.nu - 1);
        let iv = (((v + self.half[1]) / self.step).round().max(0.0) as usize).min(self.nv - 1);
        self.values[iv * self.nu + iu]
    }

    /// The contact probability of a contact at pad position `(u, v)` whose
    /// object surface shift is `shift_hand` (hand frame: `x`, `y`, `z`).
    pub fn probability(&self, shift_hand: Vec3, u: f64, v: f64) -> f64 {
        let [du, dv] = self.at(u, v);
        let e = [shift_hand[0] - du, shift_hand[1], shift_hand[2] - dv];
        let s = self.sigma * self.radius;
        (-(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) / (2.0 * s * s)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the square `[-a, a]^2` of the plane z = 0, normals +z.
    fn plate(a: f64, step: f64) -> (Vec<Vec3>, Vec<Vec3>) {
        let n = (2.0 * a / step).round() as usize + 1;
        let mut p = Vec::new();
        for i in 0..n {
            for j in 0..n {
                p.push([-a + i as f64 * step, -a + j as f64 * step, 0.0]);
            }
        }
        let normals = vec![[0.0, 0.0, 1.0]; p.len()];
        (p, normals)
    }

    #[test]
    fn flat_interior_has_no_shift_and_an_edge_does() {
        let (p, n) = plate(0.03, 0.001);
        let tree = KdTree::build(&p).unwrap();
        let centre = p
            .iter()
            .position(|q| q[0].abs() < 1e-9 && q[1].abs() < 1e-9)
            .unwrap();
        let edge = p
            .iter()
            .position(|q| (q[0] - 0.03).abs() < 1e-9 && q[1].abs() < 1e-9)
            .unwrap();
        let s = surface_shifts(&tree, &p, &n, &[centre, edge], 0.008);
        assert!(s[0].iter().all(|v| v.abs() < 1e-6), "{:?}", s[0]);
        // Half a disc: the centroid lies 4r / (3 pi) inside.
        let expected = 4.0 * 0.008 / (3.0 * std::f64::consts::PI);
        assert!((s[1][0] + expected).abs() < 6e-4, "{:?}", s[1]);
    }

    #[test]
    fn lazy_shifts_equal_the_eager_ones_bit_for_bit() {
        let (p, n) = plate(0.02, 0.0013);
        let tree = KdTree::build(&p).unwrap();
        let all: Vec<usize> = (0..p.len()).collect();
        let eager = surface_shifts(&tree, &p, &n, &all, 0.008);
        let lazy = LazySurfaceShifts::new(&tree, &p, &n, 0.008);
        // Asked out of order and twice: the first answer is kept.
        for &i in all.iter().rev().chain(&all) {
            assert_eq!(lazy.get(i).map(f64::to_bits), eager[i].map(f64::to_bits));
        }
    }

    #[test]
    fn pad_shift_is_zero_at_the_centre_and_points_inwards_at_the_border() {
        let pads = PadShifts::new(&ParallelJawGripper::pg70(), 0.008, 0.3).unwrap();
        let c = pads.at(0.0, 0.0);
        assert!(c[0].abs() < 1e-4 && c[1].abs() < 1e-4);
        let tip = pads.at(0.0, 0.03);
        assert!(tip[1] < -0.002, "{tip:?}");
        let side = pads.at(0.01, 0.0);
        assert!(side[0] < -0.002, "{side:?}");
        // A flat object under the pad centre matches best.
        let flat = pads.probability([0.0, 0.0, 0.0], 0.0, 0.0);
        let edge = pads.probability([-0.0034, -0.001, 0.0], 0.0, 0.0);
        assert!(flat > 0.99 && edge < flat && (0.0..=1.0).contains(&edge));
        assert!(PadShifts::new(&ParallelJawGripper::pg70(), 0.0, 0.3).is_err());
        assert!(PadShifts::new(&ParallelJawGripper::pg70(), 0.008, -1.0).is_err());
    }
}

//! Seeds of wrist poses: contact pairs from the two fingers' candidate sets,
//! the pad slides that keep them on the pads, and the deepest approach the
//! palm allows.

use super::{Candidate, CellMap, Context, HandPoint};
use crate::grasp::grasp_collision::HandFrameGrid;
use crate::grasp::vec3::{to_frame, Vec3};

impl Context<'_> {
    /// Wrist pose seeds of the contact pairs: centred across both contacts,
    /// with the range of approach depths `z` that keeps them on the pads
    /// (`tcp_hand[2]` the deepest, `width` the seed width); one per cell of
    /// the hand frame (the best scored at its deepest), in a fixed order.
    pub(super) fn wrist_poses(
        &self,
        a: &[HandPoint],
        b: &[HandPoint],
        pairs: &[(u32, u32)],
        axes: &[Vec3; 3],
    ) -> Vec<(Candidate, f64)> {
        let g = self.gripper;
        let m = self.options.pad_margin;
        let (hw, hl) = (0.5 * g.pad_width, 0.5 * g.pad_length);
        let cell = self.options.merge_distance.max(1e-4);
        let mut best: CellMap<[i64; 3], (Candidate, f64)> = CellMap::default();
        let sides = self.options.max_side_slides;
        for &(ia, ib) in pairs {
            let (pa, pb) = (&a[ia as usize], &b[ib as usize]);
            let x_lo = pa.p[0].max(pb.p[0]) - hw + m;
            let x_hi = pa.p[0].min(pb.p[0]) + hw - m;
            let y = 0.5 * (pa.p[1] + pb.p[1]);
            let width = pa.p[1] - pb.p[1];
            let z_lo = pa.p[2].max(pb.p[2]) - hl + m;
            let z_hi = pa.p[2].min(pb.p[2]) + hl - m;
            // Sideways slides: centred, then spread evenly over the range that
            // keeps both contacts on the pads, at least a slide step apart.
            let count = if sides > 1 {
                (((x_hi - x_lo) / self.options.slide_step).floor() as usize + 1).min(sides)
            } else {
                1
            };
            for k in 0..count {
                let x = if count == 1 {
                    0.5 * (x_lo + x_hi)
                } else {
                    x_lo + (x_hi - x_lo) * k as f64 / (count - 1) as f64
                };
                let score = self.pads.probability(
                    to_frame(axes, self.shifts.get(pa.index)),
                    pa.p[0] - x,
                    pa.p[2] - z_hi,
                ) * self.pads.probability(
                    to_frame(axes, self.shifts.get(pb.index)),
                    pb.p[0] - x,
                    pb.p[2] - z_hi,
                );
                let tcp_hand = [x, y, z_hi];
                let key = [0, 1, 2].map(|i| (tcp_hand[i] / cell).floor() as i64);
                let candidate = Candidate {
                    key,
                    tcp_hand,
                    width,
                    score,
                    contacts: [ia as usize, ib as usize],
                    points: [pa.p, pb.p],
                    normals: [pa.n, pb.n],
                };
                best.entry(key)
                    .and_modify(|(c, lo)| {
                        if score > c.score || (score == c.score && candidate.contacts < c.contacts)
                        {
                            *c = candidate;
                            *lo = z_lo;
                        }
                    })
                    .or_insert((candidate, z_lo));
            }
        }
        let mut list: Vec<(Candidate, f64)> = best.into_values().collect();
        list.sort_by_key(|c| c.0.key);
        list
    }

    /// The deepest approach of a seed the palm allows: the palm stops the
    /// clearance short of the nearest scene point over its footprint (points already
    /// behind the corridor of the deepest pose do not count).
    pub(super) fn deepest(&self, grid: &HandFrameGrid, seed: &Candidate) -> f64 {
        let footprint = self.palm_footprint(seed);
        let nearest = grid.nearest_z(footprint.lo, footprint.hi, footprint.floor);
        seed.tcp_hand[2].min(self.palm_stop(nearest))
    }

    /// What [`Context::deepest`] asks of the scene for `seed`.
    pub(super) fn palm_footprint(&self, seed: &Candidate) -> PalmFootprint {
        let g = self.gripper;
        let [x, y, z_hi] = seed.tcp_hand;
        let [px, py, pz] = g.palm_size;
        let half_len = 0.5 * g.pad_length;
        PalmFootprint {
            lo: [x - 0.5 * px, y - 0.5 * py],
            hi: [x + 0.5 * px, y + 0.5 * py],
            floor: z_hi - half_len - pz - self.options.approach_distance,
        }
    }

    /// The deepest TCP `z` the palm allows in front of a scene point at hand `z`
    /// = `nearest` (non-decreasing in `nearest`).
    pub(super) fn palm_stop(&self, nearest: f64) -> f64 {
        nearest + 0.5 * self.gripper.pad_length - self.options.palm_clearance.max(1e-6)
    }
}

/// The scene points that stop the palm of a seed: those over hand `x`, `y`
/// in `[lo, hi]` with hand `z` at least `floor`.
pub(super) struct PalmFootprint {
    pub lo: [f64; 2],
    pub hi: [f64; 2],
    pub floor: f64,
}

impl PalmFootprint {
    /// Whether hand-frame point `q` stops the palm.
    #[inline]
    pub fn holds(&self, q: Vec3) -> bool {
        q[1] >= self.lo[1]
            && q[1] <= self.hi[1]
            && q[0] >= self.lo[0]
            && q[0] <= self.hi[0]
            && q[2] >= self.floor
    }
}

/// The candidates of each finger (indices of `points`, in their order) that
/// some candidate of the other lies a jaw width from along unit `closing`
/// (finger 0's beyond finger 1's by a width in `widths`): no other can be in
/// a contact pair. Widths do not change as the approach turns about the
/// closing axis, so one test serves every approach; it spares pairing the
/// two flat ends of a tall bottle, which face each other too far apart.
pub(super) fn a_width_apart(
    points: &[Vec3],
    closing: Vec3,
    (w_lo, w_hi): (f64, f64),
    finger0: &[usize],
    finger1: &[usize],
) -> (Vec<usize>, Vec<usize>) {
    let along = |i: &usize| crate::grasp::vec3::dot(points[*i], closing);
    let sorted = |set: &[usize]| {
        let mut v: Vec<f64> = set.iter().map(along).collect();
        v.sort_by(f64::total_cmp);
        v
    };
    let (y0, y1) = (sorted(finger0), sorted(finger1));
    // Whether some value of sorted `ys` lies in [lo, hi], with room for the
    // rounding of the pairing's own subtraction (keeping too many is harmless).
    let any_in = |ys: &[f64], lo: f64, hi: f64| {
        let first = ys.partition_point(|&v| v < lo - 1e-9);
        first < ys.len() && ys[first] <= hi + 1e-9
    };
    let keep0 = finger0
        .iter()
        .copied()
        .filter(|i| {
            let y = along(i);
            any_in(&y1, y - w_hi, y - w_lo)
        })
        .collect();
    let keep1 = finger1
        .iter()
        .copied()
        .filter(|i| {
            let y = along(i);
            any_in(&y0, y + w_lo, y + w_hi)
        })
        .collect();
    (keep0, keep1)
}

#[cfg(test)]
mod tests {
    use super::a_width_apart;

    #[test]
    fn only_candidates_a_jaw_width_from_the_other_finger_are_kept() {
        // Along the closing axis z: finger 0 at 5 and 20 cm, finger 1 at 0 and 12 cm.
        let points = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.05],
            [0.0, 0.02, 0.2],
            [0.0, 0.0, 0.12],
        ];
        let (a, b) = a_width_apart(&points, [0.0, 0.0, 1.0], (0.01, 0.066), &[1, 2], &[0, 3]);
        // 5 cm is a width beyond 0; 20 cm is 8 beyond 12, too far; 12 has nothing beyond it in range.
        assert_eq!((a, b), (vec![1], vec![0]));
        // Finger 1 beyond finger 0 is no width at all.
        let (a, b) = a_width_apart(&points, [0.0, 0.0, 1.0], (0.01, 0.066), &[0], &[1]);
        assert!(a.is_empty() && b.is_empty());
    }
}

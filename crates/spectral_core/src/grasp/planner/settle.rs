//! Closing the jaws of a seed pose onto the surface: the contact patches under
//! the pads, their normals, and the force-closure test between them.

use super::{Candidate, Context, HandPoint};
use crate::grasp::force_closure::antipodal;
use crate::grasp::grasp_collision::HandFrameGrid;
use crate::grasp::gripper::HandBox;
use crate::grasp::vec3::{add, from_frame, norm, scale, to_frame, Vec3};

/// The contact patch lists of the two pads (hand-frame points with their
/// scene indices), kept from one settle to the next to spare allocations.
pub(super) type Patches = [Vec<(Vec3, usize)>; 2];

/// Why a seed pose did not settle into a candidate (the discriminant counts them).
#[derive(Debug, Clone, Copy)]
pub(super) enum Settle {
    NoContact = 0,
    Width = 1,
    Patch = 2,
    ForceClosure = 3,
}

impl Context<'_> {
    /// Closes the jaws of a seed pose: each pad stops at the first scene point
    /// in its path (the extreme one across its footprint), the hand centres
    /// on the two contacts, and the pair must lie on the object, fit the jaws
    /// and be in force closure. The settled candidate, scored by LoCoMo times
    /// the stability factor.
    pub(super) fn settle(
        &self,
        grid: &HandFrameGrid,
        seed: &Candidate,
        a: &[HandPoint],
        b: &[HandPoint],
        axes: &[Vec3; 3],
        patches: &mut Patches,
    ) -> std::result::Result<Candidate, Settle> {
        let g = self.gripper;
        let (hw, hl) = (0.5 * g.pad_width, 0.5 * g.pad_length);
        let [x, y, z] = seed.tcp_hand;
        let (sa, sb) = (&a[seed.contacts[0]], &b[seed.contacts[1]]);
        let reach = 0.5 * self.model.pregrasp_opening(seed.width) + g.pad_thickness;
        let column = |y0: f64, y1: f64| HandBox {
            lo: [x - hw, y0, z - hl],
            hi: [x + hw, y1, z + hl],
        };
        // The contact patches: what lies within the tolerance of each pad.
        // Force passes between the patches where they face each other most
        // directly: the point of each nearest (across the closing axis) to the other.
        let depth = self.options.contact_tolerance;
        let [patch0, patch1] = patches;
        let (e0, _) = grid
            .pad_contact(&column(sb.p[1], y + reach), true, depth, patch0)
            .ok_or(Settle::NoContact)?;
        let n0 = self.patch_normal(patch0, axes).ok_or(Settle::Patch)?;
        // The closing axis must lie in each patch's friction cone (a part of
        // the force-closure test below). Most seeds fail here, so the test
        // comes before the second pad's contact is looked for; the order
        // changes only which count of `PlanStats::unsettled` a seed adds to.
        let closing = [0.0, 1.0, 0.0];
        if !self.cone.contains(n0, closing) {
            return Err(Settle::ForceClosure);
        }
        let (e1, _) = grid
            .pad_contact(&column(y - reach, sa.p[1]), false, depth, patch1)
            .ok_or(Settle::NoContact)?;
        let width = e0[1] - e1[1];
        let (w_lo, w_hi) = self.width_range;
        if width < w_lo || width > w_hi {
            return Err(Settle::Width);
        }
        let n1 = self.patch_normal(patch1, axes).ok_or(Settle::Patch)?;
        if !self.cone.contains(scale(n1, -1.0), closing) {
            return Err(Settle::ForceClosure);
        }
        let centroid1 = scale(
            patch1.iter().fold([0.0; 3], |acc, (q, _)| add(acc, *q)),
            1.0 / patch1.len() as f64,
        );
        let (q0, s0) = nearest_across(patch0, centroid1).ok_or(Settle::Patch)?;
        let (q1, s1) = nearest_across(patch1, q0).ok_or(Settle::Patch)?;
        if !antipodal(self.cone, q0, n0, q1, n1, closing) {
            return Err(Settle::ForceClosure);
        }
        let (o0, o1) = (self.object_index(s0), self.object_index(s1));
        let centre = 0.5 * (e0[1] + e1[1]);
        let score =
            self.pads
                .probability(to_frame(axes, self.shifts.get(o0)), q0[0] - x, q0[2] - z)
                * self
                    .pads
                    .probability(to_frame(axes, self.shifts.get(o1)), q1[0] - x, q1[2] - z);
        let tcp_hand = [x, centre, z];
        let on_pad = |patch: &[(Vec3, usize)]| {
            let sum = patch.iter().fold([0.0; 3], |acc, (q, _)| add(acc, *q));
            let k = 1.0 / patch.len() as f64;
            [sum[0] * k - x, sum[2] * k - z]
        };
        let score = score
            * self.stability.factor(
                axes,
                from_frame(axes, tcp_hand),
                [on_pad(patch0), on_pad(patch1)],
            );
        let cell = self.options.merge_distance.max(1e-4);
        Ok(Candidate {
            key: [0, 1, 2].map(|i| (tcp_hand[i] / cell).floor() as i64),
            tcp_hand,
            width,
            score,
            contacts: [s0, s1],
            points: [q0, q1],
            normals: [n0, n1],
        })
    }

    /// The mean object normal of a contact patch (hand frame); None if a
    /// point of the patch belongs to another object or the normals cancel.
    fn patch_normal(&self, patch: &[(Vec3, usize)], axes: &[Vec3; 3]) -> Option<Vec3> {
        let mut n = [0.0; 3];
        for &(_, s) in patch {
            n = add(n, self.normals[self.scene_object[s]?]);
        }
        let length = norm(n);
        (length > 1e-9).then(|| to_frame(axes, scale(n, 1.0 / length)))
    }
}

/// The point of `patch` nearest to `target` across the closing axis (in hand
/// `x`, `z`), with its scene index.
fn nearest_across(patch: &[(Vec3, usize)], target: Vec3) -> Option<(Vec3, usize)> {
    // Ties go to the smaller index (distances are sums of squares: no NaN, no -0).
    let mut best: Option<(f64, Vec3, usize)> = None;
    for &(q, i) in patch {
        let d = (q[0] - target[0]).powi(2) + (q[2] - target[2]).powi(2);
        if best.is_none_or(|(bd, _, bi)| d < bd || (d == bd && i < bi)) {
            best = Some((d, q, i));
        }
    }
    best.map(|(_, q, i)| (q, i))
}

//! Before a hand orientation's scene is binned: whether the palm stops every
//! wrist pose seed before the pads reach its contacts. Then the orientation
//! slides, settles and checks nothing, and needs no hand-frame grid (about
//! half the orientations of a lone object without a grasp end so).

use super::{Approach, Context};
use crate::grasp::vec3::Vec3;

impl Context<'_> {
    /// Whether [`Context::deepest`] of every seed of `approach` lies below the
    /// seed's shallowest depth (so [`Context::grasps_of`] tries no slide),
    /// shown by a witness per seed: a scene point over the palm's footprint
    /// whose palm stop is too shallow. The grid's nearest point over the
    /// footprint is that one or a nearer one, so its answer agrees. False
    /// where a seed has no witness among the points looked at (the grid then
    /// answers, as without this test). `hand(i)`:
    /// the hand coordinates of scene point `i`, bit for bit as the grid has
    /// them; `witness`: the scene point tried first, the last witness on return.
    pub(super) fn palm_stops_every_seed(
        &self,
        approach: &Approach,
        hand: impl Fn(usize) -> Vec3,
        witness: &mut usize,
    ) -> bool {
        let n = self.scene.len();
        approach.seeds.iter().all(|(seed, z_lo)| {
            let limit = shallowest(*z_lo);
            if seed.tcp_hand[2] < limit {
                return true;
            }
            let footprint = self.palm_footprint(seed);
            let stops = |i: usize| {
                let q = hand(i);
                footprint.holds(q) && self.palm_stop(q[2]) < limit
            };
            // The palms of neighbouring seeds mostly meet the same point, and
            // a palm that stops meets many: the last witness is tried first,
            // then every few scene points (a seed without a witness then
            // takes the grid's answer).
            if *witness < n && stops(*witness) {
                return true;
            }
            match (0..n).step_by(SAMPLE_STRIDE).find(|&i| stops(i)) {
                Some(i) => {
                    *witness = i;
                    true
                }
                None => false,
            }
        })
    }
}

/// Every how many scene points a witness is looked for.
const SAMPLE_STRIDE: usize = 32;

/// The shallowest TCP depth a seed slides to, from the depth `z_lo` that
/// keeps its contacts on the pads (the slide loop stops below it).
pub(super) fn shallowest(z_lo: f64) -> f64 {
    z_lo - 1e-12
}

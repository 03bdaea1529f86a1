//! The two approaches half a turn apart about a closing axis (hand `x` and
//! `z` negated) share one binning of the scene: the grid is binned in the
//! first's frame and answers the second's queries mirrored.

use super::{Approach, Context, OrientationGrasps, Projection};
use crate::grasp::grasp_collision::HandFrameGrid;

impl Context<'_> {
    /// The grasps of the approach `direct` and of `turned` (None: no contact
    /// pair), `turn` the cosine and sine of `direct` about the closing axis
    /// of `projection` (the scene in that axis's basis, filled);
    /// `witness` as in [`Context::palm_stops_every_seed`].
    pub(super) fn grasps_of_pair(
        &self,
        grid: &mut HandFrameGrid,
        witness: &mut usize,
        (projection, turn): (&Projection, (f64, f64)),
        direct: Option<Approach>,
        turned: Option<Approach>,
    ) -> [OrientationGrasps; 2] {
        let (points, across) = (&*projection.points, projection.across);
        let hand = |i: usize| points.hand(turn, i);
        let turned_hand = |i: usize| {
            let [x, y, z] = hand(i);
            [-x, y, -z]
        };
        let pairs_only =
            |a: &Option<Approach>| (Vec::new(), a.as_ref().map_or(0, |a| a.n_pairs), 0, [0; 8]);
        let mut out = [pairs_only(&direct), pairs_only(&turned)];
        // When the palm stops every seed of both (or of the one present),
        // nothing slides: only the contact pairs count, and no grid is binned.
        let stopped = direct
            .as_ref()
            .is_none_or(|a| self.palm_stops_every_seed(a, hand, witness))
            && turned
                .as_ref()
                .is_none_or(|a| self.palm_stops_every_seed(a, turned_hand, witness));
        if stopped {
            return out;
        }
        let mirror =
            |(lo, hi): ([f64; 3], [f64; 3])| ([-hi[0], lo[1], -hi[2]], [-lo[0], hi[1], -lo[2]]);
        let window = [
            direct.as_ref().map(|a| a.window),
            turned.as_ref().map(|a| mirror(a.window)),
        ]
        .into_iter()
        .flatten()
        .reduce(|(alo, ahi), (blo, bhi)| {
            (
                [0, 1, 2].map(|i| alo[i].min(blo[i])),
                [0, 1, 2].map(|i| ahi[i].max(bhi[i])),
            )
        })
        .expect("an approach with contact pairs");
        // No point lies outside `across`: the grid need not span more.
        let window = (
            [
                window.0[0].max(across.0[0]),
                window.0[1].max(across.0[1]),
                window.0[2],
            ],
            [
                window.1[0].min(across.1[0]),
                window.1[1].min(across.1[1]),
                window.1[2],
            ],
        );
        grid.rebuild_about_axis(points, turn, self.kinds, window);
        if let Some(d) = &direct {
            out[0] = self.grasps_of(grid, d);
        }
        if let Some(t) = &turned {
            grid.set_mirrored(true);
            out[1] = self.grasps_of(grid, t);
        }
        out
    }
}

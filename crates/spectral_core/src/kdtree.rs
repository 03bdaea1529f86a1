//! A static kd-tree over points of R^3: built once in O(n log n), then queried
//! for the k nearest neighbours of a point or for every point within a radius.
//!
//! The tree keeps its own copy of the points, reordered so that every node
//! covers a contiguous range; leaves hold up to [`LEAF_SIZE`] points. Splits are
//! at the median along the axis of largest extent of the node's points, so the
//! depth is at most `ceil(log2(n / LEAF_SIZE)) + 1` whatever the distribution.
//! Queries take `&self` and can run from many threads at once.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};

/// Most points in a leaf; smaller leaves make deeper trees, larger ones more
/// distance evaluations per visited leaf.
pub const LEAF_SIZE: usize = 8;

/// A point found by a query: its index in the slice the tree was built from
/// and its squared Euclidean distance to the query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Index into the points given to [`KdTree::build`].
    pub index: usize,
    /// Squared distance to the query point.
    pub dist_sq: f64,
}

/// One node, covering `points[start..end]`: a leaf, or a split at `split`
/// along `axis` into the children `left` (coordinates <= split) and `right`
/// (coordinates >= split).
#[derive(Debug, Clone, Copy)]
struct Node {
    start: u32,
    end: u32,
    /// 0, 1, 2 for a split along x, y, z; [`LEAF`] for a leaf.
    axis: u8,
    split: f64,
    left: u32,
    right: u32,
}

const LEAF: u8 = 3;

/// A static kd-tree over `[f64; 3]` points (see the module documentation).
#[derive(Debug, Clone)]
pub struct KdTree {
    /// The points, reordered so that each node covers a contiguous range.
    points: Vec<[f64; 3]>,
    /// `indices[j]`: index in the caller's slice of `points[j]`.
    indices: Vec<u32>,
    nodes: Vec<Node>,
}

impl KdTree {
    /// Builds the tree over `points` (copied).
    ///
    /// Errors: `points` empty, holding a NaN or infinite coordinate, or more
    /// than `u32::MAX` points.
    pub fn build(points: &[[f64; 3]]) -> Result<Self> {
        if points.is_empty() {
            return Err(SpectralError::Empty {
                what: "points",
                unit: "point",
            });
        }
        check_finite(points, "points")?;
        if points.len() > u32::MAX as usize {
            return Err(SpectralError::OutOfRange {
                what: "number of points",
                accepted: format!("at most {}", u32::MAX),
                got: points.len().to_string(),
            });
        }
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 1);
        build_node(points, &mut order, 0, &mut nodes);
        let reordered = order.iter().map(|&i| points[i as usize]).collect();
        Ok(Self {
            points: reordered,
            indices: order,
            nodes,
        })
    }

    /// Number of points in the tree (at least one).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a tree holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The nearest point to `query` (ties go to either).
    pub fn nearest(&self, query: [f64; 3]) -> Neighbour {
        let mut best = Neighbour {
            index: usize::MAX,
            dist_sq: f64::INFINITY,
        };
        self.nearest_in(0, &query, &|_| true, &mut best, false);
        best
    }

    /// The nearest point to `query` if one lies within `max_distance`; the search
    /// prunes with that bound from the start, so queries far from every point
    /// (the hidden side of a model in ICP) stay cheap.
    pub fn nearest_within(&self, query: [f64; 3], max_distance: f64) -> Option<Neighbour> {
        self.bounded_nearest(query, max_distance, &|_| true, false)
    }

    /// As [`KdTree::nearest_within`], among only the points whose index (in
    /// the slice the tree was built from) passes `keep`.
    pub fn nearest_within_where(
        &self,
        query: [f64; 3],
        max_distance: f64,
        keep: impl Fn(usize) -> bool,
    ) -> Option<Neighbour> {
        self.bounded_nearest(query, max_distance, &keep, false)
    }

    /// The nearest point to `query` within `max_distance` (boundary included)
    /// among those whose index passes `keep`, ties in distance by the smaller
    /// index: the first of [`KdTree::within_radius`] that passes, without
    /// gathering the others.
    pub fn first_within_where(
        &self,
        query: [f64; 3],
        max_distance: f64,
        keep: impl Fn(usize) -> bool,
    ) -> Option<Neighbour> {
        if max_distance.is_nan() || max_distance < 0.0 {
            return None;
        }
        self.bounded_nearest(query, max_distance, &keep, true)
    }

    /// The nearest point passing `keep` nearer than `max_distance` (as near,
    /// too, with `ties`: see [`KdTree::nearest_in`]), if any.
    fn bounded_nearest(
        &self,
        query: [f64; 3],
        max_distance: f64,
        keep: &impl Fn(usize) -> bool,
        ties: bool,
    ) -> Option<Neighbour> {
        let mut best = Neighbour {
            index: usize::MAX,
            dist_sq: max_distance * max_distance,
        };
        self.nearest_in(0, &query, keep, &mut best, ties);
        (best.index != usize::MAX).then_some(best)
    }

    /// As [`KdTree::nearest_within`], starting from `guess`, a point known to
    /// lie `guess.dist_sq` from `query` (e.g. last iteration's match): its
    /// distance prunes the search from the start.
    pub fn nearest_within_from(
        &self,
        query: [f64; 3],
        max_distance: f64,
        guess: Neighbour,
    ) -> Option<Neighbour> {
        let bound = max_distance * max_distance;
        let mut best = if guess.dist_sq < bound {
            guess
        } else {
            Neighbour {
                index: usize::MAX,
                dist_sq: bound,
            }
        };
        self.nearest_in(0, &query, &|_| true, &mut best, false);
        (best.index != usize::MAX).then_some(best)
    }

    /// Whether some point within `radius` of `query` (boundary included)
    /// passes `accept` (given its index in the slice the tree was built
    /// from); the search stops at the first.
    pub fn any_within(&self, query: [f64; 3], radius: f64, accept: impl Fn(usize) -> bool) -> bool {
        radius >= 0.0 && self.any_in(0, &query, radius * radius, &accept)
    }

    /// The `min(k, len)` nearest points to `query`, nearest first.
    pub fn knn(&self, query: [f64; 3], k: usize) -> Vec<Neighbour> {
        let mut out = Vec::with_capacity(k.min(self.len()));
        self.knn_into(query, k, &mut out);
        out
    }

    /// As [`KdTree::knn`], writing into `out` (cleared first) so that a loop
    /// of queries can reuse one buffer.
    pub fn knn_into(&self, query: [f64; 3], k: usize, out: &mut Vec<Neighbour>) {
        out.clear();
        if k == 0 {
            return;
        }
        let k = k.min(self.len());
        self.knn_in(0, &query, k, out);
    }

    /// Every point within distance `radius` of `query` (boundary included),
    /// nearest first; ties in distance by index. A negative or NaN radius
    /// finds nothing.
    pub fn within_radius(&self, query: [f64; 3], radius: f64) -> Vec<Neighbour> {
        let mut out = Vec::new();
        self.within_radius_unordered(query, radius, &mut out);
        out.sort_by(|a, b| a.dist_sq.total_cmp(&b.dist_sq).then(a.index.cmp(&b.index)));
        out
    }

    /// As [`KdTree::within_radius`], in the tree's order (no sort), into `out`
    /// (cleared first): for callers that visit every neighbour anyway.
    pub fn within_radius_unordered(&self, query: [f64; 3], radius: f64, out: &mut Vec<Neighbour>) {
        out.clear();
        if radius >= 0.0 {
            self.radius_in(0, &query, radius * radius, out);
        }
    }

    /// Improves `best` with the points under `node` nearer to `q` that pass
    /// `keep`; with `ties`, a point as near as `best` and of smaller index
    /// wins too (and subtrees as far as `best` are searched).
    fn nearest_in(
        &self,
        node: usize,
        q: &[f64; 3],
        keep: &impl Fn(usize) -> bool,
        best: &mut Neighbour,
        ties: bool,
    ) {
        let n = self.nodes[node];
        if n.axis == LEAF {
            for j in n.start as usize..n.end as usize {
                let d = dist_sq(&self.points[j], q);
                let i = self.indices[j] as usize;
                let better = d < best.dist_sq || (ties && d == best.dist_sq && i < best.index);
                if better && keep(i) {
                    *best = Neighbour {
                        index: i,
                        dist_sq: d,
                    };
                }
            }
            return;
        }
        let diff = q[n.axis as usize] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.nearest_in(near as usize, q, keep, best, ties);
        let gap = diff * diff;
        if gap < best.dist_sq || (ties && gap == best.dist_sq) {
            self.nearest_in(far as usize, q, keep, best, ties);
        }
    }

    fn knn_in(&self, node: usize, q: &[f64; 3], k: usize, out: &mut Vec<Neighbour>) {
        let n = self.nodes[node];
        if n.axis == LEAF {
            for j in n.start as usize..n.end as usize {
                let d = dist_sq(&self.points[j], q);
                if out.len() < k || d < out[k - 1].dist_sq {
                    insert_sorted(
                        out,
                        k,
                        Neighbour {
                            index: self.indices[j] as usize,
                            dist_sq: d,
                        },
                    );
                }
            }
            return;
        }
        let diff = q[n.axis as usize] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.knn_in(near as usize, q, k, out);
        if out.len() < k || diff * diff < out[k - 1].dist_sq {
            self.knn_in(far as usize, q, k, out);
        }
    }

    fn radius_in(&self, node: usize, q: &[f64; 3], r_sq: f64, out: &mut Vec<Neighbour>) {
        let n = self.nodes[node];
        if n.axis == LEAF {
            for j in n.start as usize..n.end as usize {
                let d = dist_sq(&self.points[j], q);
                if d <= r_sq {
                    out.push(Neighbour {
                        index: self.indices[j] as usize,
                        dist_sq: d,
                    });
                }
            }
            return;
        }
        let diff = q[n.axis as usize] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.radius_in(near as usize, q, r_sq, out);
        if diff * diff <= r_sq {
            self.radius_in(far as usize, q, r_sq, out);
        }
    }

    fn any_in(
        &self,
        node: usize,
        q: &[f64; 3],
        r_sq: f64,
        accept: &impl Fn(usize) -> bool,
    ) -> bool {
        let n = self.nodes[node];
        if n.axis == LEAF {
            return (n.start as usize..n.end as usize)
                .any(|j| dist_sq(&self.points[j], q) <= r_sq && accept(self.indices[j] as usize));
        }
        let diff = q[n.axis as usize] - n.split;
        let (near, far) = if diff < 0.0 {
            (n.left, n.right)
        } else {
            (n.right, n.left)
        };
        self.any_in(near as usize, q, r_sq, accept)
            || (diff * diff <= r_sq && self.any_in(far as usize, q, r_sq, accept))
    }
}

/// Distance from each point of `query` to its nearest point of `reference`
/// (Euclidean, not squared), computed in parallel.
///
/// Errors: either set empty or holding a NaN or infinite coordinate.
pub fn nearest_distances(query: &[[f64; 3]], reference: &[[f64; 3]]) -> Result<Vec<f64>> {
    if query.is_empty() {
        return Err(SpectralError::Empty {
            what: "query",
            unit: "point",
        });
    }
    check_finite(query, "query")?;
    let tree = KdTree::build(reference).map_err(|e| match e {
        SpectralError::Empty { unit, .. } => SpectralError::Empty {
            what: "reference",
            unit,
        },
        SpectralError::NonFinite { index, .. } => SpectralError::NonFinite {
            what: "reference",
            index,
        },
        other => other,
    })?;
    Ok(query
        .par_iter()
        .with_min_len(256)
        .map(|q| tree.nearest(*q).dist_sq.sqrt())
        .collect())
}

/// `NonFinite` naming the first point with a NaN or infinite coordinate.
pub(crate) fn check_finite(points: &[[f64; 3]], what: &'static str) -> Result<()> {
    match points.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        Some(index) => Err(SpectralError::NonFinite { what, index }),
        None => Ok(()),
    }
}

#[inline]
fn dist_sq(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz
}

/// Inserts `item` into `out` (sorted by distance, at most `k` long), dropping
/// the farthest when full. The caller has checked that `item` belongs.
#[inline]
fn insert_sorted(out: &mut Vec<Neighbour>, k: usize, item: Neighbour) {
    if out.len() == k {
        out.pop();
    }
    let mut pos = out.len();
    while pos > 0 && out[pos - 1].dist_sq > item.dist_sq {
        pos -= 1;
    }
    out.insert(pos, item);
}

/// Builds the subtree over `order` (a sub-slice starting at `offset` of the
/// whole ordering), pushes its nodes and returns the index of its root.
fn build_node(points: &[[f64; 3]], order: &mut [u32], offset: usize, nodes: &mut Vec<Node>) -> u32 {
    let id = nodes.len() as u32;
    let (start, end) = (offset as u32, (offset + order.len()) as u32);
    let leaf = Node {
        start,
        end,
        axis: LEAF,
        split: 0.0,
        left: 0,
        right: 0,
    };
    nodes.push(leaf);
    if order.len() <= LEAF_SIZE {
        return id;
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in order.iter() {
        let p = points[i as usize];
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    if hi[axis] <= lo[axis] {
        // All points coincide: nothing to split.
        return id;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        points[a as usize][axis].total_cmp(&points[b as usize][axis])
    });
    let split = points[order[mid] as usize][axis];
    // Left holds coordinates <= split, right >= split; a query with
    // coordinate < split goes left first. Both sides are searched whenever
    // the plane is closer than the current bound, so ties are safe.
    let (left_part, right_part) = order.split_at_mut(mid);
    let left = build_node(points, left_part, offset, nodes);
    let right = build_node(points, right_part, offset + mid, nodes);
    nodes[id as usize] = Node {
        start,
        end,
        axis: axis as u8,
        split,
        left,
        right,
    };
    id
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_points(n: usize, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-2.0..2.0),
                    rng.gen_range(-0.5..0.5),
                ]
            })
            .collect()
    }

    fn brute_sorted(points: &[[f64; 3]], q: [f64; 3]) -> Vec<Neighbour> {
        let mut all: Vec<Neighbour> = points
            .iter()
            .enumerate()
            .map(|(index, p)| Neighbour {
                index,
                dist_sq: dist_sq(p, &q),
            })
            .collect();
        all.sort_by(|a, b| a.dist_sq.total_cmp(&b.dist_sq).then(a.index.cmp(&b.index)));
        all
    }

    #[test]
    fn knn_matches_brute_force() {
        let points = random_points(2000, 1);
        let tree = KdTree::build(&points).unwrap();
        for (t, q) in random_points(200, 2).into_iter().enumerate() {
            let k = [1, 3, 16, 50][t % 4];
            let got = tree.knn(q, k);
            let want = brute_sorted(&points, q);
            assert_eq!(got.len(), k);
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(g.dist_sq, w.dist_sq);
            }
            // Distances ascending.
            assert!(got.windows(2).all(|w| w[0].dist_sq <= w[1].dist_sq));
        }
    }

    #[test]
    fn nearest_matches_brute_force() {
        let points = random_points(777, 3);
        let tree = KdTree::build(&points).unwrap();
        for q in random_points(300, 4) {
            let got = tree.nearest(q);
            let want = brute_sorted(&points, q)[0];
            assert_eq!(got.dist_sq, want.dist_sq);
            assert_eq!(dist_sq(&points[got.index], &q), got.dist_sq);
        }
    }

    #[test]
    fn radius_matches_brute_force() {
        let points = random_points(1500, 5);
        let tree = KdTree::build(&points).unwrap();
        for q in random_points(100, 6) {
            let r = 0.3;
            let got = tree.within_radius(q, r);
            let want: Vec<Neighbour> = brute_sorted(&points, q)
                .into_iter()
                .filter(|n| n.dist_sq <= r * r)
                .collect();
            assert_eq!(got, want);
        }
        assert!(tree.within_radius([0.0; 3], -1.0).is_empty());
    }

    #[test]
    fn first_within_where_is_the_first_of_the_radius_search_that_passes() {
        // A grid: many points at exactly the same distance, so ties decide.
        let points: Vec<[f64; 3]> = (0..1000)
            .map(|i| [(i % 10) as f64, (i / 10 % 10) as f64, (i / 100) as f64])
            .collect();
        let tree = KdTree::build(&points).unwrap();
        for (k, q) in random_points(200, 9).into_iter().enumerate() {
            let q = q.map(|v| (v * 10.0).round() / 2.0);
            let keep = |i: usize| !(i * 7 + k).is_multiple_of(5);
            for radius in [0.0, 1.0, 1.5, 3.0] {
                let expected = tree
                    .within_radius(q, radius)
                    .into_iter()
                    .find(|nb| keep(nb.index));
                assert_eq!(tree.first_within_where(q, radius, keep), expected);
            }
        }
        assert_eq!(tree.first_within_where([0.0; 3], -1.0, |_| true), None);
        assert_eq!(tree.first_within_where([0.0; 3], f64::NAN, |_| true), None);
    }

    #[test]
    fn k_larger_than_n_and_duplicates() {
        let mut points = vec![[1.0, 1.0, 1.0]; 40];
        points.push([0.0, 0.0, 0.0]);
        let tree = KdTree::build(&points).unwrap();
        let got = tree.knn([0.1, 0.0, 0.0], 100);
        assert_eq!(got.len(), 41);
        assert_eq!(got[0].index, 40);
        assert!(tree.knn([0.0; 3], 0).is_empty());
        let mut seen: Vec<usize> = got.iter().map(|n| n.index).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..41).collect::<Vec<_>>());
    }

    #[test]
    fn nearest_distances_matches_brute_force() {
        let reference = random_points(1000, 7);
        let query = random_points(500, 8);
        let got = nearest_distances(&query, &reference).unwrap();
        for (q, d) in query.iter().zip(&got) {
            let want = brute_sorted(&reference, *q)[0].dist_sq.sqrt();
            assert!((d - want).abs() < 1e-15);
        }
    }

    #[test]
    fn rejects_bad_input() {
        assert!(matches!(
            KdTree::build(&[]),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            KdTree::build(&[[0.0; 3], [f64::NAN, 0.0, 0.0]]),
            Err(SpectralError::NonFinite { index: 1, .. })
        ));
        assert!(matches!(
            nearest_distances(&[[0.0; 3]], &[]),
            Err(SpectralError::Empty {
                what: "reference",
                ..
            })
        ));
        assert!(matches!(
            nearest_distances(&[[f64::INFINITY, 0.0, 0.0]], &[[0.0; 3]]),
            Err(SpectralError::NonFinite { what: "query", .. })
        ));
    }

    #[test]
    fn nearest_within_agrees_with_brute_force() {
        let points = random_points(2000, 21);
        let tree = KdTree::build(&points).unwrap();
        for (i, q) in random_points(200, 22).into_iter().enumerate() {
            let radius = 0.02 + 0.1 * (i % 5) as f64;
            let brute = points
                .iter()
                .enumerate()
                .map(|(j, p)| (j, dist_sq(p, &q)))
                .filter(|&(_, d)| d <= radius * radius)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let found = tree.nearest_within(q, radius);
            assert_eq!(found.map(|n| n.index), brute.map(|b| b.0));
        }
    }

    #[test]
    fn nearest_within_where_agrees_with_brute_force() {
        let points = random_points(2000, 23);
        let tree = KdTree::build(&points).unwrap();
        for (i, q) in random_points(200, 24).into_iter().enumerate() {
            let radius = 0.05 + 0.1 * (i % 5) as f64;
            let keep = |j: usize| j % 7 == i % 7;
            let brute = points
                .iter()
                .enumerate()
                .filter(|&(j, _)| keep(j))
                .map(|(j, p)| (j, dist_sq(p, &q)))
                .filter(|&(_, d)| d <= radius * radius)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let found = tree.nearest_within_where(q, radius, keep);
            assert_eq!(found.map(|n| n.index), brute.map(|b| b.0));
        }
    }

    #[test]
    fn a_search_from_any_guess_finds_the_nearest_within_reach() {
        let points = random_points(2000, 25);
        let tree = KdTree::build(&points).unwrap();
        for (i, q) in random_points(200, 26).into_iter().enumerate() {
            let radius = 0.05 + 0.1 * (i % 5) as f64;
            // Guesses near and far, inside and outside the reach.
            let j = (i * 37) % points.len();
            let guess = Neighbour {
                index: j,
                dist_sq: dist_sq(&points[j], &q),
            };
            let found = tree.nearest_within_from(q, radius, guess);
            assert_eq!(
                found.map(|n| n.index),
                tree.nearest_within(q, radius).map(|n| n.index)
            );
        }
    }

    #[test]
    fn any_within_agrees_with_brute_force() {
        let points = random_points(2000, 27);
        let tree = KdTree::build(&points).unwrap();
        for (i, q) in random_points(300, 28).into_iter().enumerate() {
            let radius = 0.02 + 0.05 * (i % 4) as f64;
            let accept = |j: usize| j % 11 == i % 11;
            let brute = points
                .iter()
                .enumerate()
                .any(|(j, p)| accept(j) && dist_sq(p, &q) <= radius * radius);
            assert_eq!(tree.any_within(q, radius, accept), brute);
        }
        assert!(!tree.any_within(points[0], -1.0, |_| true));
    }
}

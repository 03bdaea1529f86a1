//! Whether an object rests on the table alone: its centroid stands over the
//! patch where it touches the table (the convex hull of its points within a
//! gap of the table, seen from above). Otherwise neighbours hold it up too,
//! under the part of it that is off the table: a box lying on a can, a
//! screwdriver with one end on the table and the other on a bottle.

/// Whether the object of surface samples `points` (world frame, z up) rests
/// on the table at `height` alone: some points lie within `gap` above it, and
/// the centroid of all lies over their convex hull, or within `tolerance` of it.
pub fn rests_on_table(points: &[[f64; 3]], height: f64, gap: f64, tolerance: f64) -> bool {
    let touching: Vec<[f64; 2]> = points
        .iter()
        .filter(|p| p[2] <= height + gap)
        .map(|p| [p[0], p[1]])
        .collect();
    if touching.is_empty() {
        return false;
    }
    let n = points.len() as f64;
    let centroid = [0, 1].map(|a| points.iter().map(|p| p[a]).sum::<f64>() / n);
    distance_to_hull(&convex_hull(touching), centroid) <= tolerance
}

/// The convex hull of `points` counter-clockwise (Andrew's monotone chain);
/// one or two points where they do not span an area.
fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let turn = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // The lower chain left to right, then the upper right to left, each
    // dropping points that do not turn left; each chain's last point starts the other.
    let chain = |ordered: &mut dyn Iterator<Item = [f64; 2]>| {
        let mut out: Vec<[f64; 2]> = Vec::new();
        for p in ordered {
            while out.len() >= 2 && turn(out[out.len() - 2], out[out.len() - 1], p) <= 0.0 {
                out.pop();
            }
            out.push(p);
        }
        out.pop();
        out
    };
    let mut hull = chain(&mut points.iter().copied());
    hull.extend(chain(&mut points.iter().rev().copied()));
    hull
}

/// Distance from `q` to the convex polygon `hull` (counter-clockwise, or one
/// or two points): 0 inside.
fn distance_to_hull(hull: &[[f64; 2]], q: [f64; 2]) -> f64 {
    let segment = |a: [f64; 2], b: [f64; 2]| {
        let (d, e) = ([b[0] - a[0], b[1] - a[1]], [q[0] - a[0], q[1] - a[1]]);
        let length = d[0] * d[0] + d[1] * d[1];
        let t = if length > 0.0 {
            ((e[0] * d[0] + e[1] * d[1]) / length).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (e[0] - t * d[0]).hypot(e[1] - t * d[1])
    };
    let edges = || (0..hull.len()).map(|i| (hull[i], hull[(i + 1) % hull.len()]));
    let inside = hull.len() >= 3
        && edges()
            .all(|(a, b)| (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= 0.0);
    if inside {
        return 0.0;
    }
    edges()
        .map(|(a, b)| segment(a, b))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points every `step` over the faces of the box `lo`..`hi`.
    fn box_points(lo: [f64; 3], hi: [f64; 3], step: f64) -> Vec<[f64; 3]> {
        let count = |a: usize| ((hi[a] - lo[a]) / step).round() as usize;
        let mut out = Vec::new();
        for i in 0..=count(0) {
            for j in 0..=count(1) {
                for k in 0..=count(2) {
                    let on_face = [
                        i == 0 || i == count(0),
                        j == 0 || j == count(1),
                        k == 0 || k == count(2),
                    ];
                    if on_face.iter().any(|&f| f) {
                        let t = [i, j, k].map(|v| v as f64 * step);
                        out.push([lo[0] + t[0], lo[1] + t[1], lo[2] + t[2]]);
                    }
                }
            }
        }
        out
    }

    #[test]
    fn a_box_on_the_table_rests_on_it_and_a_raised_one_does_not() {
        let flat = box_points([0.0, 0.0, 0.0], [0.1, 0.06, 0.04], 0.005);
        assert!(rests_on_table(&flat, 0.0, 0.005, 0.004));
        let raised: Vec<_> = flat.iter().map(|p| [p[0], p[1], p[2] + 0.03]).collect();
        assert!(!rests_on_table(&raised, 0.0, 0.005, 0.004));
    }

    #[test]
    fn a_leaning_rod_is_held_up_and_a_lying_cylinder_is_not() {
        // A rod 20 cm long from the table up to 10 cm, its centroid 9 cm off its foot.
        let rod: Vec<[f64; 3]> = (0..=200)
            .flat_map(|i| {
                let t = i as f64 / 200.0;
                (0..8).map(move |k| {
                    let a = std::f64::consts::TAU * k as f64 / 8.0;
                    [0.18 * t, 0.004 * a.cos(), 0.004 + 0.1 * t + 0.004 * a.sin()]
                })
            })
            .collect();
        assert!(!rests_on_table(&rod, 0.0, 0.005, 0.004));
        // A cylinder of radius 3 cm lying along x: it touches along a line under its centroid.
        let lying: Vec<[f64; 3]> = (0..=50)
            .flat_map(|i| {
                (0..60).map(move |k| {
                    let a = std::f64::consts::TAU * k as f64 / 60.0;
                    [0.004 * i as f64, 0.03 * a.cos(), 0.03 + 0.03 * a.sin()]
                })
            })
            .collect();
        assert!(rests_on_table(&lying, 0.0, 0.005, 0.004));
    }

    #[test]
    fn hulls_of_few_points_still_measure_distance() {
        assert_eq!(
            distance_to_hull(&convex_hull(vec![[0.0, 0.0]]), [3.0, 4.0]),
            5.0
        );
        let segment = convex_hull(vec![[0.0, 0.0], [1.0, 0.0], [0.5, 0.0]]);
        assert!((distance_to_hull(&segment, [0.5, 0.2]) - 0.2).abs() < 1e-12);
        let square = convex_hull(vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
        ]);
        assert_eq!(square.len(), 4);
        assert_eq!(distance_to_hull(&square, [0.3, 0.7]), 0.0);
        assert!((distance_to_hull(&square, [1.5, 0.5]) - 0.5).abs() < 1e-12);
    }
}

//! Surface normals of a point cloud by principal component analysis of each
//! point's neighbourhood, oriented towards the camera that saw the point.
//!
//! For point `p_i` with `k` nearest neighbours `q_1..q_k` (the point itself
//! included), the normal is the unit eigenvector of the smallest eigenvalue of
//! the covariance `C = sum_j (q_j - m)(q_j - m)^T`, `m` the neighbours' mean:
//! the direction in which the neighbourhood is thinnest. Its sign is chosen so
//! that `dot(n_i, v - p_i) > 0`, `v` the viewpoint of the camera that saw
//! `p_i`. A neighbourhood without a thinnest direction (all points coincident
//! or collinear) still gets a unit vector, but its direction is arbitrary
//! among the equally thin ones.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::kdtree::{check_finite, KdTree, Neighbour};

/// Smallest neighbourhood that defines a plane.
pub const MIN_NEIGHBOURS: usize = 3;

/// Unit normals of `points`, one per point, from their `k` nearest neighbours
/// (the point itself counted), each facing `viewpoints[view_index[i]]`.
///
/// Runs in parallel over the points. Errors: `points` or `viewpoints` empty
/// or holding NaN/infinite coordinates; `k` outside `3..=points.len()`;
/// `view_index` not one entry per point or naming a viewpoint that does not
/// exist.
pub fn estimate_normals(
    points: &[[f64; 3]],
    k: usize,
    viewpoints: &[[f64; 3]],
    view_index: &[usize],
) -> Result<Vec<[f64; 3]>> {
    let tree = KdTree::build(points)?;
    if k < MIN_NEIGHBOURS || k > points.len() {
        return Err(SpectralError::OutOfRange {
            what: "k (neighbours per normal)",
            accepted: format!(
                "between {MIN_NEIGHBOURS} and the number of points ({})",
                points.len()
            ),
            got: k.to_string(),
        });
    }
    if viewpoints.is_empty() {
        return Err(SpectralError::Empty {
            what: "viewpoints",
            unit: "viewpoint",
        });
    }
    check_finite(viewpoints, "viewpoints")?;
    if view_index.len() != points.len() {
        return Err(SpectralError::ShapeMismatch {
            what: "view_index",
            expected: format!("({},) (one entry per point)", points.len()),
            got: format!("({},)", view_index.len()),
        });
    }
    if let Some(i) = view_index.iter().position(|&v| v >= viewpoints.len()) {
        return Err(SpectralError::OutOfRange {
            what: "view_index",
            accepted: format!(
                "an index below the number of viewpoints ({})",
                viewpoints.len()
            ),
            got: format!("{} at point {i}", view_index[i]),
        });
    }
    Ok(points
        .par_iter()
        .zip(view_index.par_iter())
        .with_min_len(64)
        .map_init(
            || Vec::with_capacity(k),
            |buffer: &mut Vec<Neighbour>, (p, &view)| {
                tree.knn_into(*p, k, buffer);
                let normal = pca_normal(points, buffer);
                orient_towards(normal, *p, viewpoints[view])
            },
        )
        .collect())
}

/// The unit eigenvector of the smallest eigenvalue of the neighbours'
/// covariance (two passes: mean, then centred second moments).
fn pca_normal(points: &[[f64; 3]], neighbours: &[Neighbour]) -> [f64; 3] {
    let inv = 1.0 / neighbours.len() as f64;
    let mut mean = [0.0; 3];
    for n in neighbours {
        let q = points[n.index];
        for a in 0..3 {
            mean[a] += q[a];
        }
    }
    mean.iter_mut().for_each(|m| *m *= inv);
    let mut c = [[0.0; 3]; 3];
    for n in neighbours {
        let q = points[n.index];
        let d = [q[0] - mean[0], q[1] - mean[1], q[2] - mean[2]];
        for r in 0..3 {
            for s in r..3 {
                c[r][s] += d[r] * d[s];
            }
        }
    }
    c[1][0] = c[0][1];
    c[2][0] = c[0][2];
    c[2][1] = c[1][2];
    let (values, vectors) = symmetric_eigen3(c);
    let smallest = (0..3)
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    let v = [
        vectors[0][smallest],
        vectors[1][smallest],
        vectors[2][smallest],
    ];
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / len, v[1] / len, v[2] / len]
}

/// `n` or `-n`, whichever has a positive dot product with `viewpoint - p`
/// (`n` unchanged when the viewpoint lies in the tangent plane).
fn orient_towards(n: [f64; 3], p: [f64; 3], viewpoint: [f64; 3]) -> [f64; 3] {
    let dot =
        n[0] * (viewpoint[0] - p[0]) + n[1] * (viewpoint[1] - p[1]) + n[2] * (viewpoint[2] - p[2]);
    if dot < 0.0 {
        [-n[0], -n[1], -n[2]]
    } else {
        n
    }
}

/// Eigen-decomposition of the symmetric 3x3 matrix `a` by cyclic Jacobi
/// rotations: the eigenvalues (unordered) and the matrix whose column `j` is
/// the unit eigenvector of eigenvalue `j`. Robust for repeated and zero
/// eigenvalues; converges to machine precision in a handful of sweeps.
pub fn symmetric_eigen3(mut a: [[f64; 3]; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale: f64 = a.iter().flatten().map(|x| x * x).sum();
    for _sweep in 0..64 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off <= scale * 1e-36 || off == 0.0 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[p][q];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
            let t = if theta.abs() > 1e150 {
                0.5 / theta
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            a[p][p] -= t * apq;
            a[q][q] += t * apq;
            a[p][q] = 0.0;
            a[q][p] = 0.0;
            let r = 3 - p - q;
            let (arp, arq) = (a[r][p], a[r][q]);
            a[r][p] = c * arp - s * arq;
            a[p][r] = a[r][p];
            a[r][q] = s * arp + c * arq;
            a[q][r] = a[r][q];
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    #[test]
    fn jacobi_diagonalises() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..200 {
            let e: [f64; 6] = std::array::from_fn(|_| rng.gen_range(-1.0..1.0));
            let m = [[e[0], e[1], e[2]], [e[1], e[3], e[4]], [e[2], e[4], e[5]]];
            let (values, vectors) = symmetric_eigen3(m);
            for j in 0..3 {
                let x = [vectors[0][j], vectors[1][j], vectors[2][j]];
                assert!((dot(x, x) - 1.0).abs() < 1e-12);
                for r in 0..3 {
                    let mx = m[r][0] * x[0] + m[r][1] * x[1] + m[r][2] * x[2];
                    assert!((mx - values[j] * x[r]).abs() < 1e-12);
                }
            }
        }
        // Repeated and zero eigenvalues.
        let (values, _) = symmetric_eigen3([[0.0; 3]; 3]);
        assert_eq!(values, [0.0; 3]);
        let (values, _) = symmetric_eigen3([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]]);
        assert_eq!(values, [2.0, 2.0, 0.0]);
    }

    #[test]
    fn plane_normals_are_exact_and_face_viewpoint() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        // Plane through c spanned by u, w; normal u x w.
        let u = [0.6, 0.8, 0.0];
        let w = [0.0, 0.0, 1.0];
        let normal = [0.8, -0.6, 0.0];
        let c = [0.3, -0.2, 1.0];
        let points: Vec<[f64; 3]> = (0..2000)
            .map(|_| {
                let (a, b): (f64, f64) = (rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
                [
                    c[0] + a * u[0] + b * w[0],
                    c[1] + a * u[1] + b * w[1],
                    c[2] + a * u[2] + b * w[2],
                ]
            })
            .collect();
        // Two cameras on either side of the plane.
        let viewpoints = [[5.0, -3.0, 0.0], [-5.0, 3.0, 0.0]];
        let view_index: Vec<usize> = (0..points.len()).map(|i| i % 2).collect();
        let normals = estimate_normals(&points, 16, &viewpoints, &view_index).unwrap();
        for (i, n) in normals.iter().enumerate() {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            for a in 0..3 {
                assert!((n[a] - sign * normal[a]).abs() < 1e-6, "{n:?}");
            }
            let p = points[i];
            let v = viewpoints[view_index[i]];
            assert!(dot(*n, [v[0] - p[0], v[1] - p[1], v[2] - p[2]]) > 0.0);
        }
    }

    #[test]
    fn sphere_normals_are_radial() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let radius = 0.1;
        let points: Vec<[f64; 3]> = (0..20000)
            .map(|_| loop {
                let d: [f64; 3] = [
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                ];
                let len = dot(d, d).sqrt();
                if len > 0.1 && len <= 1.0 {
                    break [
                        radius * d[0] / len,
                        radius * d[1] / len,
                        radius * d[2] / len,
                    ];
                }
            })
            .collect();
        // Camera at the centre: normals point inwards.
        let normals = estimate_normals(&points, 16, &[[0.0; 3]], &vec![0; points.len()]).unwrap();
        let mut worst: f64 = 1.0;
        for (p, n) in points.iter().zip(&normals) {
            let inward = [-p[0] / radius, -p[1] / radius, -p[2] / radius];
            worst = worst.min(dot(*n, inward));
        }
        assert!(worst > 0.995, "worst cosine {worst}");
    }

    #[test]
    fn rejects_bad_input() {
        let points = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let vp = [[0.0, 0.0, 1.0]];
        let idx = [0, 0, 0];
        assert!(estimate_normals(&points, 3, &vp, &idx).is_ok());
        assert!(matches!(
            estimate_normals(&[], 3, &vp, &[]),
            Err(SpectralError::Empty { .. })
        ));
        let mut nan = points.clone();
        nan[2][1] = f64::NAN;
        assert!(matches!(
            estimate_normals(&nan, 3, &vp, &idx),
            Err(SpectralError::NonFinite { index: 2, .. })
        ));
        for k in [0, 2, 4] {
            assert!(matches!(
                estimate_normals(&points, k, &vp, &idx),
                Err(SpectralError::OutOfRange { .. })
            ));
        }
        assert!(matches!(
            estimate_normals(&points, 3, &[], &idx),
            Err(SpectralError::Empty { .. })
        ));
        assert!(matches!(
            estimate_normals(&points, 3, &[[f64::NAN; 3]], &idx),
            Err(SpectralError::NonFinite { .. })
        ));
        assert!(matches!(
            estimate_normals(&points, 3, &vp, &[0, 0]),
            Err(SpectralError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            estimate_normals(&points, 3, &vp, &[0, 1, 0]),
            Err(SpectralError::OutOfRange { .. })
        ));
    }
}

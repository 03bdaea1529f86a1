//! A discretised reference path (the zero-force trajectory of eq. traj_force):
//! waypoints `T_world_tcp`, parametrised by arc length `s` of the positions.
//! Between two waypoints the position is interpolated linearly and the
//! orientation by slerp with the same fraction, so the orientation follows
//! the path parameter.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::error::{HapticError, Result};

/// Segments shorter than this (m) are merged into their neighbour.
const MIN_SEGMENT: f64 = 1e-9;

/// The point of a path at a parameter: pose, unit tangent, and the angular
/// velocity per metre of travel along the path (world frame, rad/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Arc length from the first waypoint (m).
    pub s: f64,
    pub pose: Isometry3<f64>,
    pub tangent: Vector3<f64>,
    pub angular_rate: Vector3<f64>,
}

/// A reference path (see the module documentation).
#[derive(Debug, Clone)]
pub struct ReferencePath {
    poses: Vec<Isometry3<f64>>,
    /// `s[i]`: arc length at waypoint i.
    s: Vec<f64>,
    /// Per segment: unit tangent and angular rate (rad/m).
    tangents: Vec<Vector3<f64>>,
    rates: Vec<Vector3<f64>>,
}

impl ReferencePath {
    /// A path through `waypoints` (at least two, of positive total length).
    /// Consecutive waypoints at the same position keep the later orientation.
    pub fn new(waypoints: &[Isometry3<f64>]) -> Result<Self> {
        let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(waypoints.len());
        for (i, w) in waypoints.iter().enumerate() {
            if !w.translation.vector.iter().all(|v| v.is_finite())
                || !w.rotation.coords.iter().all(|v| v.is_finite())
            {
                return Err(HapticError::NonFinite {
                    what: "path waypoints",
                    index: i,
                });
            }
            match poses.last_mut() {
                Some(last)
                    if (w.translation.vector - last.translation.vector).norm() < MIN_SEGMENT =>
                {
                    *last = *w
                }
                _ => poses.push(*w),
            }
        }
        if poses.len() < 2 {
            return Err(HapticError::Empty {
                what: "reference path",
                min: 2,
                unit: "waypoints at distinct positions are",
            });
        }
        let mut s = Vec::with_capacity(poses.len());
        let mut tangents = Vec::with_capacity(poses.len() - 1);
        let mut rates = Vec::with_capacity(poses.len() - 1);
        s.push(0.0);
        for pair in poses.windows(2) {
            let d = pair[1].translation.vector - pair[0].translation.vector;
            let length = d.norm();
            s.push(s.last().copied().unwrap_or(0.0) + length);
            tangents.push(d / length);
            let turn = crate::pose::rotation_error(&pair[1].rotation, &pair[0].rotation);
            rates.push(turn / length);
        }
        Ok(Self {
            poses,
            s,
            tangents,
            rates,
        })
    }

    /// Total arc length (m).
    pub fn length(&self) -> f64 {
        self.s[self.s.len() - 1]
    }

    /// The waypoints kept (at distinct positions).
    pub fn waypoints(&self) -> &[Isometry3<f64>] {
        &self.poses
    }

    fn point_on_segment(&self, segment: usize, fraction: f64) -> PathPoint {
        let a = &self.poses[segment];
        let b = &self.poses[segment + 1];
        let position = a.translation.vector.lerp(&b.translation.vector, fraction);
        let rotation = UnitQuaternion::from_scaled_axis(
            self.rates[segment] * (fraction * (self.s[segment + 1] - self.s[segment])),
        ) * a.rotation;
        PathPoint {
            s: self.s[segment] + fraction * (self.s[segment + 1] - self.s[segment]),
            pose: Isometry3::from_parts(Translation3::from(position), rotation),
            tangent: self.tangents[segment],
            angular_rate: self.rates[segment],
        }
    }

    /// The point at arc length `s` (clamped to the path).
    pub fn at(&self, s: f64) -> PathPoint {
        let s = s.clamp(0.0, self.length());
        let segment = match self.s.partition_point(|&v| v <= s) {
            0 => 0,
            n => (n - 1).min(self.tangents.len() - 1),
        };
        let length = self.s[segment + 1] - self.s[segment];
        self.point_on_segment(segment, ((s - self.s[segment]) / length).clamp(0.0, 1.0))
    }

    /// The point of the path closest in position to `position` (`X_r^*` of eq.
    /// traj_force): the nearest of the per-segment orthogonal projections.
    pub fn closest(&self, position: &Vector3<f64>) -> PathPoint {
        let mut best = (f64::INFINITY, 0usize, 0.0f64);
        for (i, tangent) in self.tangents.iter().enumerate() {
            let a = &self.poses[i].translation.vector;
            let length = self.s[i + 1] - self.s[i];
            let along = (position - a).dot(tangent).clamp(0.0, length);
            let d2 = (a + tangent * along - position).norm_squared();
            if d2 < best.0 {
                best = (d2, i, along / length);
            }
        }
        self.point_on_segment(best.1, best.2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn l_path() -> ReferencePath {
        let z = Vector3::z();
        ReferencePath::new(&[
            Isometry3::new(Vector3::new(0.0, 0.0, 0.0), Vector3::zeros()),
            Isometry3::new(Vector3::new(1.0, 0.0, 0.0), z * FRAC_PI_2),
            Isometry3::new(Vector3::new(1.0, 1.0, 0.0), z * FRAC_PI_2),
        ])
        .unwrap()
    }

    #[test]
    fn closest_projects_onto_the_nearest_segment() {
        let path = l_path();
        let p = path.closest(&Vector3::new(0.25, 0.3, 0.0));
        assert!((p.s - 0.25).abs() < 1e-12);
        assert!((p.pose.translation.vector - Vector3::new(0.25, 0.0, 0.0)).norm() < 1e-12);
        let q = path.closest(&Vector3::new(1.4, 0.6, 0.0));
        assert!((q.s - 1.6).abs() < 1e-12);
        // before the start and past the end it clamps to the ends
        assert_eq!(path.closest(&Vector3::new(-1.0, 0.0, 0.0)).s, 0.0);
        assert!((path.closest(&Vector3::new(1.0, 5.0, 0.0)).s - 2.0).abs() < 1e-12);
    }

    #[test]
    fn orientation_is_interpolated_with_the_parameter() {
        let path = l_path();
        for f in [0.0, 0.3, 0.5, 1.0] {
            let p = path.at(f);
            let expected = UnitQuaternion::from_scaled_axis(Vector3::z() * FRAC_PI_2 * f);
            assert!(p.pose.rotation.angle_to(&expected) < 1e-12, "f = {f}");
        }
        assert!((path.at(0.5).angular_rate - Vector3::z() * FRAC_PI_2).norm() < 1e-12);
        assert!(path.at(1.5).angular_rate.norm() < 1e-12);
    }

    #[test]
    fn rejects_degenerate_paths() {
        let p = Isometry3::identity();
        assert!(ReferencePath::new(&[p, p]).is_err());
        assert!(ReferencePath::new(&[p]).is_err());
    }
}

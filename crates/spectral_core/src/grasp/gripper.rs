//! The parallel-jaw gripper: its dimensions, the boxes of its palm and
//! fingers, and its finger contact surfaces as a point-normal cloud.
//!
//! Hand frame (TCP): origin midway between the two finger-pad centres, `z` the
//! approach direction (palm towards fingertips), `y` the closing axis (the jaws
//! move along `+-y`), `x = y cross z`. The pads span `z` in `[-L/2, L/2]` and
//! `x` in `[-W/2, W/2]`; the palm is the box behind them, `z` in
//! `[-L/2 - palm_z, -L/2]`. The finger on `+y` is finger 0, the one on `-y`
//! finger 1.

use crate::error::{Result, SpectralError};

/// Dimensions of a parallel-jaw gripper (metres). Every one is a parameter;
/// [`ParallelJawGripper::pg70`] gives the Schunk PG70-like default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParallelJawGripper {
    /// Largest distance between the inner pad faces.
    pub max_opening: f64,
    /// Smallest distance between the inner pad faces (fully closed).
    pub min_opening: f64,
    /// Pad length along the approach axis `z`.
    pub pad_length: f64,
    /// Pad width along `x`.
    pub pad_width: f64,
    /// Pad (finger) thickness along the closing axis `y`.
    pub pad_thickness: f64,
    /// Palm box size along `x`, `y`, `z`.
    pub palm_size: [f64; 3],
}

/// Points and their unit normals.
pub type PointNormals = (Vec<[f64; 3]>, Vec<[f64; 3]>);

/// An axis-aligned box in the hand frame: `lo <= q <= hi` componentwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandBox {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
}

impl HandBox {
    /// Whether hand-frame point `q` lies in the box (boundary included).
    #[inline]
    pub fn contains(&self, q: [f64; 3]) -> bool {
        (0..3).all(|i| q[i] >= self.lo[i] && q[i] <= self.hi[i])
    }

    /// Centre and half extents.
    pub fn centre_half(&self) -> ([f64; 3], [f64; 3]) {
        let c = [0, 1, 2].map(|i| 0.5 * (self.lo[i] + self.hi[i]));
        let h = [0, 1, 2].map(|i| 0.5 * (self.hi[i] - self.lo[i]));
        (c, h)
    }

    /// The box moved by `offset`.
    pub fn shifted(&self, offset: [f64; 3]) -> Self {
        Self {
            lo: [0, 1, 2].map(|i| self.lo[i] + offset[i]),
            hi: [0, 1, 2].map(|i| self.hi[i] + offset[i]),
        }
    }
}

impl ParallelJawGripper {
    /// The PG70-like default: 0.070 m max opening, pads 0.060 long, 0.020 wide,
    /// 0.010 thick, palm 0.080 x 0.112 x 0.078 behind the fingers.
    pub fn pg70() -> Self {
        Self {
            max_opening: 0.070,
            min_opening: 0.0,
            pad_length: 0.060,
            pad_width: 0.020,
            pad_thickness: 0.010,
            palm_size: [0.080, 0.112, 0.078],
        }
    }

    /// Checks that the dimensions describe a gripper the planner can use.
    pub fn validate(&self) -> Result<()> {
        let named = [
            ("max_opening", self.max_opening),
            ("pad_length", self.pad_length),
            ("pad_width", self.pad_width),
            ("pad_thickness", self.pad_thickness),
            ("palm_size[0]", self.palm_size[0]),
            ("palm_size[1]", self.palm_size[1]),
            ("palm_size[2]", self.palm_size[2]),
        ];
        for (what, value) in named {
            if !(value.is_finite() && value > 0.0 && value < 10.0) {
                return Err(SpectralError::OutOfRange {
                    what: "gripper dimension",
                    accepted: format!("{what} a length in (0, 10) m"),
                    got: value.to_string(),
                });
            }
        }
        if !(self.min_opening.is_finite()
            && self.min_opening >= 0.0
            && self.min_opening < self.max_opening)
        {
            return Err(SpectralError::OutOfRange {
                what: "min_opening",
                accepted: format!("in [0, max_opening = {}) m", self.max_opening),
                got: self.min_opening.to_string(),
            });
        }
        if self.palm_size[0] < self.pad_width {
            return Err(SpectralError::OutOfRange {
                what: "palm_size[0]",
                accepted: format!("at least the pad width {} m", self.pad_width),
                got: self.palm_size[0].to_string(),
            });
        }
        if self.palm_size[1] < self.max_opening {
            return Err(SpectralError::OutOfRange {
                what: "palm_size[1]",
                accepted: format!("at least the max opening {} m", self.max_opening),
                got: self.palm_size[1].to_string(),
            });
        }
        Ok(())
    }

    /// The palm box in the hand frame.
    pub fn palm_box(&self) -> HandBox {
        let [px, py, pz] = self.palm_size;
        let back = -0.5 * self.pad_length;
        HandBox {
            lo: [-0.5 * px, -0.5 * py, back - pz],
            hi: [0.5 * px, 0.5 * py, back],
        }
    }

    /// The box of finger `finger` (0 on `+y`, 1 on `-y`) at jaw opening `opening`.
    pub fn finger_box(&self, finger: usize, opening: f64) -> HandBox {
        let inner = 0.5 * opening;
        let outer = inner + self.pad_thickness;
        let (y0, y1) = if finger == 0 {
            (inner, outer)
        } else {
            (-outer, -inner)
        };
        HandBox {
            lo: [-0.5 * self.pad_width, y0, -0.5 * self.pad_length],
            hi: [0.5 * self.pad_width, y1, 0.5 * self.pad_length],
        }
    }

    /// Finger contact surfaces at jaw opening `opening` as a point-normal cloud
    /// in the hand frame: the two inner pad faces sampled on a grid of step
    /// `spacing`, normals pointing out of the pads (towards the object between
    /// them): `-y` on finger 0, `+y` on finger 1. Points of finger 0 come first.
    pub fn contact_surfaces(&self, opening: f64, spacing: f64) -> Result<PointNormals> {
        if !(spacing.is_finite() && spacing > 0.0 && spacing <= self.pad_width) {
            return Err(SpectralError::OutOfRange {
                what: "pad sampling spacing",
                accepted: format!("a length in (0, {}] m", self.pad_width),
                got: spacing.to_string(),
            });
        }
        let (u, v) = pad_grid(self.pad_width, self.pad_length, spacing);
        let mut points = Vec::with_capacity(2 * u.len() * v.len());
        let mut normals = Vec::with_capacity(points.capacity());
        for sign in [1.0, -1.0] {
            for &z in &v {
                for &x in &u {
                    points.push([x, sign * 0.5 * opening, z]);
                    normals.push([0.0, -sign, 0.0]);
                }
            }
        }
        Ok((points, normals))
    }
}

/// Sample coordinates across a `width x length` pad, centred, step about `spacing`.
pub(crate) fn pad_grid(width: f64, length: f64, spacing: f64) -> (Vec<f64>, Vec<f64>) {
    let axis = |extent: f64| {
        let count = ((extent / spacing).round() as usize).max(1);
        let step = extent / count as f64;
        (0..count)
            .map(|i| -0.5 * extent + (i as f64 + 0.5) * step)
            .collect::<Vec<f64>>()
    };
    (axis(width), axis(length))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pg70_is_valid_and_boxes_follow_the_hand_frame() {
        let g = ParallelJawGripper::pg70();
        g.validate().unwrap();
        let palm = g.palm_box();
        assert!(palm.hi[2] <= -0.5 * g.pad_length + 1e-15);
        let f0 = g.finger_box(0, 0.05);
        let f1 = g.finger_box(1, 0.05);
        assert!((f0.lo[1] - 0.025).abs() < 1e-15 && (f1.hi[1] + 0.025).abs() < 1e-15);
        assert!(f0.contains([0.0, 0.03, 0.0]) && !f0.contains([0.0, 0.02, 0.0]));
    }

    #[test]
    fn contact_surfaces_face_each_other() {
        let g = ParallelJawGripper::pg70();
        let (p, n) = g.contact_surfaces(0.04, 0.002).unwrap();
        assert_eq!(p.len(), 2 * 10 * 30);
        for (q, m) in p.iter().zip(&n) {
            // Each normal points towards the other pad.
            assert!(q[1] * m[1] < 0.0);
            assert!(q[0].abs() < 0.01 && q[2].abs() < 0.03);
        }
    }

    #[test]
    fn rejects_impossible_dimensions() {
        let mut g = ParallelJawGripper::pg70();
        g.max_opening = -0.01;
        assert!(g.validate().is_err());
        let mut g = ParallelJawGripper::pg70();
        g.min_opening = 0.08;
        assert!(g.validate().is_err());
        let mut g = ParallelJawGripper::pg70();
        g.palm_size[1] = 0.05;
        assert!(g.validate().is_err());
        assert!(ParallelJawGripper::pg70()
            .contact_surfaces(0.05, 0.0)
            .is_err());
    }
}

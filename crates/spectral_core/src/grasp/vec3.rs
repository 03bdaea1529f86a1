//! The few 3-vector operations the grasp planner needs, on plain `[f64; 3]`.

pub type Vec3 = [f64; 3];

#[inline]
pub fn add(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline]
pub fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub fn scale(a: Vec3, s: f64) -> Vec3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// `a / |a|`; the caller guarantees `a` is not (nearly) zero.
#[inline]
pub fn normalize(a: Vec3) -> Vec3 {
    scale(a, 1.0 / norm(a))
}

/// Hand-frame coordinates of world vector `p` for hand axes `axes = [x, y, z]`
/// (world directions): `(p.x, p.y, p.z)`, i.e. `R^T p` with `R = [x y z]`.
#[inline]
pub fn to_frame(axes: &[Vec3; 3], p: Vec3) -> Vec3 {
    [dot(axes[0], p), dot(axes[1], p), dot(axes[2], p)]
}

/// World vector of hand-frame coordinates `q`: `R q`.
#[inline]
pub fn from_frame(axes: &[Vec3; 3], q: Vec3) -> Vec3 {
    add(
        add(scale(axes[0], q[0]), scale(axes[1], q[1])),
        scale(axes[2], q[2]),
    )
}

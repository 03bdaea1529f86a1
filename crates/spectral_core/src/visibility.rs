//! Which points of a posed model the cameras could have seen.
//!
//! For each camera the scene's points are binned into a depth map (nearest
//! range per pixel of `pixel` radians, pixels indexed by
//! `floor(tan / pixel)` along the camera's x and y). A model point counts as
//! visible to a camera when it is in the camera's field of view (known when
//! the camera's pose is given, else unlimited), faces it (more squarely than
//! [`MIN_FACING_COS`]: sensors leave holes at grazing angles, which must not
//! read as misses), is not hidden behind another part of the posed model
//! itself (a z-buffer of the model's own facing points, so the inside of a
//! mug does not count), and is not hidden behind a nearer scene surface.
//! A stereo camera (the cell's structured-light sensor) measures only what
//! both of its views see, so it sees a point only when its partner view, one
//! baseline along its x axis, does as well.
//!
//! The same maps say which space in the cameras' views no ray passed
//! through ([`DepthMaps::hidden`]): it may hold surfaces no view saw.

use crate::error::{Result, SpectralError};
use crate::euler::Matrix3;
use crate::icp::validate_points;
use crate::kdtree::check_finite;
use crate::rigid::{dot, norm, sub};

/// Model points seen more obliquely than this (cosine) are not judged.
pub const MIN_FACING_COS: f64 = 0.3;

/// Points this close to the camera plane (or behind it) are not in front of it.
const MIN_DEPTH: f64 = 1e-6;

/// A pixel without a return among returns on at least this many of its
/// eight neighbours is a gap between a scan's points, not a hole the sensor
/// left ([`DepthMaps::with_backdrop`]).
pub const GAP_NEIGHBOURS: usize = 5;

/// The eight neighbours of a pixel.
const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

/// A camera: where it is, and (when its pose is known) its optical frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Camera {
    /// `T_world_camera` of an optical frame (z forward, x right, y down) with
    /// the tangents of half the horizontal and vertical field of view.
    Pose {
        rotation: Matrix3,
        origin: [f64; 3],
        tan_half_fov: [f64; 2],
    },
    /// Only a position: the camera looks at the scene's centroid and sees all around.
    Position([f64; 3]),
    /// A stereo pair: the [`Camera::Pose`] view and a second one `baseline`
    /// (m) along its x axis, with the same orientation and field of view.
    Stereo {
        rotation: Matrix3,
        origin: [f64; 3],
        tan_half_fov: [f64; 2],
        baseline: f64,
    },
}

/// One camera's depth map of the scene.
#[derive(Debug, Clone)]
struct Frame {
    origin: [f64; 3],
    /// Columns x, y, forward of the optical frame, stored as rows.
    axes: [[f64; 3]; 3],
    tan_half_fov: Option<[f64; 2]>,
    /// Pixel of the map's first cell (u, v) and the map's size.
    lo: [i64; 2],
    size: [i64; 2],
    depth: Vec<f64>,
    /// Per pixel, whether the sensor measured nothing there
    /// ([`DepthMaps::with_backdrop`]; empty without a backdrop).
    holes: Vec<bool>,
}

/// Checks the depth slack (m) of the visibility tests: finite and >= 0.
pub(crate) fn check_depth_tolerance(depth_tolerance: f64) -> Result<()> {
    if depth_tolerance.is_finite() && depth_tolerance >= 0.0 {
        Ok(())
    } else {
        Err(SpectralError::OutOfRange {
            what: "depth_tolerance",
            accepted: "finite and >= 0 (metres)".into(),
            got: depth_tolerance.to_string(),
        })
    }
}

/// Per-camera depth maps of a scene cloud.
#[derive(Debug, Clone)]
pub struct DepthMaps {
    pixel: f64,
    /// One entry per camera: the views that must all see a point (two for a
    /// stereo camera).
    cameras: Vec<Vec<Frame>>,
    /// World heights where the scan kept no point (see [`DepthMaps::with_crop_band`]).
    crop_band: Option<(f64, f64)>,
}

impl DepthMaps {
    /// Bins `scene_points` into one depth map per camera, pixels of `pixel` radians.
    ///
    /// Errors: empty or non-finite points, no camera, a pixel that is not
    /// finite and positive, a field of view outside (0, 180) degrees, a
    /// position-only camera that sees no scene point ahead of it, a stereo
    /// baseline that is not finite and positive.
    pub fn new(scene_points: &[[f64; 3]], cameras: &[Camera], pixel: f64) -> Result<Self> {
        validate_points(scene_points, "scene_points")?;
        if cameras.is_empty() {
            return Err(SpectralError::Empty {
                what: "cameras",
                unit: "camera",
            });
        }
        if !(pixel.is_finite() && pixel > 0.0) {
            return Err(SpectralError::OutOfRange {
                what: "depth-map pixel",
                accepted: "a finite angle > 0 (radians)".into(),
                got: pixel.to_string(),
            });
        }
        let n = scene_points.len() as f64;
        let centroid: [f64; 3] =
            std::array::from_fn(|a| scene_points.iter().map(|p| p[a]).sum::<f64>() / n);
        let cameras = cameras
            .iter()
            .map(|camera| {
                views_of(camera)?
                    .iter()
                    .map(|view| Frame::new(scene_points, view, centroid, pixel))
                    .collect::<Result<Vec<_>>>()
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            pixel,
            cameras,
            crop_band: None,
        })
    }

    /// The same maps for a scan that kept no point in the band of world
    /// heights `[lo, hi)` (m, along z), as a scan that crops the table drops
    /// the surfaces just above it (`lo` the table top, less a slack): posed
    /// model points in the band are not visible, for no camera could have
    /// recorded them, and points below it, inside the table, all are (the
    /// scene holds nothing there to explain them, so a pose sunk into the
    /// table scores the less).
    pub fn with_crop_band(self, lo: f64, hi: f64) -> Result<Self> {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(SpectralError::OutOfRange {
                what: "crop band",
                accepted: "finite heights lo <= hi (m)".into(),
                got: format!("[{lo}, {hi})"),
            });
        }
        Ok(Self {
            crop_band: Some((lo, hi)),
            ..self
        })
    }

    /// The same maps with `backdrop` binned in too: what the cameras saw that
    /// the scene cloud leaves out (the table top a scan crops, anything off
    /// the table). Every pixel in view then holds a return unless the sensor
    /// measured nothing there, as it does where it sees a surface at a
    /// grazing angle or from one stereo view only: such a hole says that its
    /// ray met something, not where, so [`DepthMaps::hidden`] takes it as
    /// seeing through a point only where no view has the point behind a
    /// measured surface. A pixel without a return among returns on at least
    /// [`GAP_NEIGHBOURS`] of its eight neighbours is a gap between the
    /// scan's points, not a hole, and takes the nearest of their ranges. The
    /// pixels of `removed` (points left out of these maps on purpose, such
    /// as a target's own) are not holes either: they see through.
    ///
    /// Errors: non-finite backdrop or removed points.
    pub fn with_backdrop(mut self, backdrop: &[[f64; 3]], removed: &[[f64; 3]]) -> Result<Self> {
        check_finite(backdrop, "backdrop points")?;
        check_finite(removed, "removed points")?;
        let pixel = self.pixel;
        for frame in self.cameras.iter_mut().flatten() {
            let behind: Vec<_> = frame.projections(backdrop, pixel).collect();
            frame.bin(behind);
            let mut through = vec![false; frame.depth.len()];
            for (px, _) in frame.projections(removed, pixel) {
                if let Some(cell) = frame.cell(px) {
                    through[cell] = true;
                }
            }
            (frame.depth, frame.holes) = frame.holes_and_gaps(&through);
        }
        Ok(self)
    }

    /// Which of the posed model's points (scene frame, with unit normals) some
    /// camera could see; `tolerance` is the depth slack (m) of both z-tests.
    pub fn visible(&self, points: &[[f64; 3]], normals: &[[f64; 3]], tolerance: f64) -> Vec<bool> {
        let mut visible = vec![false; points.len()];
        let mut by_camera = vec![true; points.len()];
        let mut buffer = ModelDepth::default();
        for views in &self.cameras {
            by_camera.fill(true);
            for frame in views {
                buffer.fill(frame, points, normals, self.pixel);
                for (seen, pixel) in by_camera.iter_mut().zip(&buffer.pixels) {
                    *seen &= pixel.is_some_and(|(pixel, range)| {
                        let unhidden = range <= buffer.nearest(pixel) + tolerance;
                        // Not behind a nearer scene surface (no scene point: infinite depth).
                        unhidden && frame.depth_at(pixel) >= range - tolerance
                    });
                }
            }
            for (v, seen) in visible.iter_mut().zip(&by_camera) {
                *v |= *seen;
            }
        }
        if let Some((lo, hi)) = self.crop_band {
            for (v, p) in visible.iter_mut().zip(points) {
                if p[2] < lo {
                    *v = true;
                } else if p[2] < hi {
                    *v = false;
                }
            }
        }
        visible
    }

    /// Whether `point` is hidden from the cameras: in some single view's
    /// field of view (either view of a stereo pair), and in none of those
    /// views nearer, by more than `tolerance` (m), than the scene surface
    /// recorded around its pixel. The nearest range over the pixel and its
    /// eight neighbours is taken, so the gaps between sparse scene points and
    /// the borders of silhouettes do not read as seen-through space. Pixels
    /// with no scene point see through (the ray met nothing, or something the
    /// scan dropped, such as the table). A point outside every field of view
    /// is not hidden: it is outside the scan, not behind anything in it. With
    /// a backdrop ([`DepthMaps::with_backdrop`]) a hole sees through only a
    /// point that no view has behind a measured surface.
    pub fn hidden(&self, point: [f64; 3], tolerance: f64) -> bool {
        let (mut in_some_view, mut behind, mut through_hole) = (false, false, false);
        for frame in self.cameras.iter().flatten() {
            if !frame.in_view(point) {
                continue;
            }
            in_some_view = true;
            let (pixel, range) = frame.project(point, self.pixel);
            if frame.is_hole(pixel) {
                through_hole = true;
            } else if frame.nearest_around(pixel) > range + tolerance {
                return false;
            } else {
                behind = true;
            }
        }
        in_some_view && (behind || !through_hole)
    }
}

/// The posed model's own z-buffer in one view: the pixel and range of each
/// facing point in view, and the nearest range per pixel. Dense over the box
/// of pixels the model covers (tens of pixels a side, as a rule); sparse
/// (sorted pixels) when that box is far larger than the points, as for a
/// camera that sees all around and a model seen at a wide angle.
#[derive(Default)]
struct ModelDepth {
    pixels: Vec<Option<([i64; 2], f64)>>,
    lo: [i64; 2],
    size: [i64; 2],
    dense: Vec<f64>,
    sparse: Vec<([i64; 2], f64)>,
}

/// The dense box may hold this many cells per point (and this many at least).
const DENSE_CELLS_PER_POINT: i64 = 64;
const DENSE_CELLS_MIN: i64 = 1 << 16;

impl ModelDepth {
    fn fill(&mut self, frame: &Frame, points: &[[f64; 3]], normals: &[[f64; 3]], pixel: f64) {
        self.pixels.clear();
        let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
        for (p, n) in points.iter().zip(normals) {
            let to_camera = sub(frame.origin, *p);
            let facing = dot(*n, to_camera) > MIN_FACING_COS * norm(to_camera) && frame.in_view(*p);
            let projected = facing.then(|| frame.project(*p, pixel));
            if let Some((px, _)) = projected {
                for k in 0..2 {
                    lo[k] = lo[k].min(px[k]);
                    hi[k] = hi[k].max(px[k]);
                }
            }
            self.pixels.push(projected);
        }
        if lo[0] > hi[0] {
            (lo, hi) = ([0; 2], [0; 2]);
        }
        self.lo = lo;
        self.size = [0, 1].map(|k| hi[k].saturating_sub(lo[k]).saturating_add(1));
        let cells = self.size[0].saturating_mul(self.size[1]);
        let n = points.len() as i64;
        self.bin(cells <= DENSE_CELLS_MIN.max(DENSE_CELLS_PER_POINT.saturating_mul(n)));
    }

    /// The nearest range per pixel of the projected points, densely or sparsely.
    fn bin(&mut self, dense: bool) {
        self.dense.clear();
        self.sparse.clear();
        if dense {
            let cells = self.size[0] * self.size[1];
            self.dense.resize(cells as usize, f64::INFINITY);
            for &(px, range) in self.pixels.iter().flatten() {
                let c = self.cell(px);
                self.dense[c] = self.dense[c].min(range);
            }
        } else {
            self.sparse.extend(self.pixels.iter().flatten());
            self.sparse
                .sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
            // Sorted by pixel, then range: the first of each pixel is its nearest.
            self.sparse.dedup_by_key(|e| e.0);
        }
    }

    fn cell(&self, pixel: [i64; 2]) -> usize {
        ((pixel[0] - self.lo[0]) * self.size[1] + (pixel[1] - self.lo[1])) as usize
    }

    /// The nearest range at a pixel some facing point projected to.
    fn nearest(&self, pixel: [i64; 2]) -> f64 {
        if self.sparse.is_empty() {
            self.dense[self.cell(pixel)]
        } else {
            let i = self.sparse.partition_point(|e| e.0 < pixel);
            self.sparse[i].1
        }
    }
}

/// The single views of a camera (both of a stereo pair), as plain poses or positions.
fn views_of(camera: &Camera) -> Result<Vec<Camera>> {
    match *camera {
        Camera::Stereo {
            rotation,
            origin,
            tan_half_fov,
            baseline,
        } => {
            if !(baseline.is_finite() && baseline > 0.0) {
                return Err(SpectralError::OutOfRange {
                    what: "stereo baseline",
                    accepted: "a finite length > 0 (m)".into(),
                    got: baseline.to_string(),
                });
            }
            let partner = std::array::from_fn(|i| origin[i] + baseline * rotation[i][0]);
            Ok([origin, partner]
                .map(|origin| Camera::Pose {
                    rotation,
                    origin,
                    tan_half_fov,
                })
                .to_vec())
        }
        other => Ok(vec![other]),
    }
}

impl Frame {
    fn new(
        scene_points: &[[f64; 3]],
        camera: &Camera,
        centroid: [f64; 3],
        pixel: f64,
    ) -> Result<Self> {
        let (origin, axes, tan_half_fov) = match *camera {
            Camera::Pose {
                rotation,
                origin,
                tan_half_fov,
            } => {
                if !tan_half_fov.iter().all(|t| t.is_finite() && *t > 0.0) {
                    return Err(SpectralError::OutOfRange {
                        what: "camera field of view",
                        accepted: "tangents of half angles, finite and > 0".into(),
                        got: format!("{tan_half_fov:?}"),
                    });
                }
                let axes = std::array::from_fn(|c| std::array::from_fn(|r| rotation[r][c]));
                (origin, axes, Some(tan_half_fov))
            }
            Camera::Position(origin) => (origin, axes_towards(origin, centroid), None),
            Camera::Stereo { .. } => unreachable!("stereo cameras are split into their views"),
        };
        let mut frame = Frame {
            origin,
            axes,
            tan_half_fov,
            lo: [0; 2],
            size: [0; 2],
            depth: Vec::new(),
            holes: Vec::new(),
        };
        let projected: Vec<Option<([i64; 2], f64)>> = scene_points
            .iter()
            .map(|&p| frame.ahead(p).then(|| frame.project(p, pixel)))
            .collect();
        match tan_half_fov {
            Some(tan) => {
                let half = tan.map(|t| (t / pixel).ceil() as i64);
                frame.lo = [-half[0], -half[1]];
                frame.size = [2 * half[0], 2 * half[1]];
            }
            None => {
                let mut lo = [i64::MAX; 2];
                let mut hi = [i64::MIN; 2];
                for (pixel, _) in projected.iter().flatten() {
                    for a in 0..2 {
                        lo[a] = lo[a].min(pixel[a]);
                        hi[a] = hi[a].max(pixel[a]);
                    }
                }
                if lo[0] > hi[0] {
                    return Err(SpectralError::OutOfRange {
                        what: "camera position",
                        accepted: "a position with scene points in front of it".into(),
                        got: format!("{origin:?}"),
                    });
                }
                frame.lo = [lo[0] - 1, lo[1] - 1];
                frame.size = [hi[0] - lo[0] + 3, hi[1] - lo[1] + 3];
            }
        }
        crate::memory::ensure_fits(
            "a camera depth map",
            (frame.size[0] as u64 * frame.size[1] as u64) * 8,
        )?;
        frame.depth = vec![f64::INFINITY; (frame.size[0] * frame.size[1]) as usize];
        frame.bin(projected.into_iter().flatten());
        Ok(frame)
    }

    fn local(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.origin);
        self.axes.map(|axis| dot(d, axis))
    }

    fn ahead(&self, p: [f64; 3]) -> bool {
        self.local(p)[2] > MIN_DEPTH
    }

    fn in_view(&self, p: [f64; 3]) -> bool {
        let [x, y, z] = self.local(p);
        z > MIN_DEPTH
            && self
                .tan_half_fov
                .is_none_or(|[tx, ty]| x.abs() <= tx * z && y.abs() <= ty * z)
    }

    /// Pixel and range of a point (meaningful for points ahead of the camera).
    fn project(&self, p: [f64; 3], pixel: f64) -> ([i64; 2], f64) {
        let [x, y, z] = self.local(p);
        let z = if z > MIN_DEPTH { z } else { 1.0 };
        let u = (x / z / pixel).floor() as i64;
        let v = (y / z / pixel).floor() as i64;
        ([u, v], norm(sub(p, self.origin)))
    }

    /// The pixels and ranges of the `points` ahead of the camera.
    fn projections<'a>(
        &'a self,
        points: &'a [[f64; 3]],
        pixel: f64,
    ) -> impl Iterator<Item = ([i64; 2], f64)> + 'a {
        points
            .iter()
            .filter(|&&p| self.ahead(p))
            .map(move |&p| self.project(p, pixel))
    }

    /// Keeps the nearest of `projected` ranges in each pixel of the map.
    fn bin(&mut self, projected: impl IntoIterator<Item = ([i64; 2], f64)>) {
        for (pixel, range) in projected {
            if let Some(cell) = self.cell(pixel) {
                self.depth[cell] = self.depth[cell].min(range);
            }
        }
    }

    /// The map with the gaps between the scan's points filled (a pixel
    /// without a return, not `through`, with returns on at least
    /// [`GAP_NEIGHBOURS`] of its neighbours: the nearest of their ranges),
    /// and which of the other such pixels are holes.
    fn holes_and_gaps(&self, through: &[bool]) -> (Vec<f64>, Vec<bool>) {
        let [nu, nv] = self.size;
        let mut depth = self.depth.clone();
        let mut holes = vec![false; depth.len()];
        for u in 0..nu {
            for v in 0..nv {
                let cell = (u * nv + v) as usize;
                if self.depth[cell].is_finite() || through[cell] {
                    continue;
                }
                let (mut returns, mut nearest) = (0, f64::INFINITY);
                for (du, dv) in NEIGHBOURS {
                    let (a, b) = (u + du, v + dv);
                    if (0..nu).contains(&a) && (0..nv).contains(&b) {
                        let range = self.depth[(a * nv + b) as usize];
                        if range.is_finite() {
                            returns += 1;
                            nearest = nearest.min(range);
                        }
                    }
                }
                if returns >= GAP_NEIGHBOURS {
                    depth[cell] = nearest;
                } else {
                    holes[cell] = true;
                }
            }
        }
        (depth, holes)
    }

    /// Whether the sensor measured nothing at `pixel` (never without a backdrop).
    fn is_hole(&self, pixel: [i64; 2]) -> bool {
        !self.holes.is_empty() && self.cell(pixel).is_some_and(|c| self.holes[c])
    }

    fn cell(&self, pixel: [i64; 2]) -> Option<usize> {
        let (u, v) = (pixel[0] - self.lo[0], pixel[1] - self.lo[1]);
        let inside = (0..self.size[0]).contains(&u) && (0..self.size[1]).contains(&v);
        inside.then(|| (u * self.size[1] + v) as usize)
    }

    /// Nearest scene range seen through `pixel` (infinite outside the map).
    fn depth_at(&self, pixel: [i64; 2]) -> f64 {
        self.cell(pixel).map_or(f64::INFINITY, |c| self.depth[c])
    }

    /// Nearest scene range over `pixel` and its eight neighbours.
    fn nearest_around(&self, pixel: [i64; 2]) -> f64 {
        let mut nearest = f64::INFINITY;
        for du in -1..=1 {
            for dv in -1..=1 {
                nearest = nearest.min(self.depth_at([pixel[0] + du, pixel[1] + dv]));
            }
        }
        nearest
    }
}

/// Axes (as rows: x, y, forward) of a camera at `camera` looking at `target`.
fn axes_towards(camera: [f64; 3], target: [f64; 3]) -> [[f64; 3]; 3] {
    let f = sub(target, camera);
    let forward = f.map(|v| v / norm(f));
    let helper = if forward[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let x = cross(helper, forward);
    let x = x.map(|v| v / norm(x));
    [x, cross(forward, x), forward]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::euler::zyz_to_matrix;
    use crate::test_shapes::three_boxes;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The definition, point by point against every other point: facing and
    /// in view, no facing model point in the same pixel nearer by more than
    /// `tolerance`, no scene point in the same pixel nearer than that.
    fn direct(
        maps: &DepthMaps,
        scene: &[[f64; 3]],
        points: &[[f64; 3]],
        normals: &[[f64; 3]],
        tolerance: f64,
    ) -> Vec<bool> {
        let faces = |f: &Frame, p: [f64; 3], n: [f64; 3]| {
            let to_camera = sub(f.origin, p);
            dot(n, to_camera) > MIN_FACING_COS * norm(to_camera) && f.in_view(p)
        };
        (0..points.len())
            .map(|i| {
                maps.cameras.iter().any(|views| {
                    views.iter().all(|f| {
                        if !faces(f, points[i], normals[i]) {
                            return false;
                        }
                        let (pixel, range) = f.project(points[i], maps.pixel);
                        let self_hidden = (0..points.len()).any(|j| {
                            faces(f, points[j], normals[j]) && {
                                let (q, r) = f.project(points[j], maps.pixel);
                                q == pixel && r + tolerance < range
                            }
                        });
                        let in_map = f.cell(pixel).is_some();
                        let scene_hidden = in_map
                            && scene.iter().any(|&s| {
                                f.ahead(s) && {
                                    let (q, r) = f.project(s, maps.pixel);
                                    q == pixel && r < range - tolerance
                                }
                            });
                        !self_hidden && !scene_hidden
                    })
                })
            })
            .collect()
    }

    #[test]
    fn visibility_matches_the_direct_definition() {
        let (model, model_normals) = three_boxes(1500, 1);
        let r = zyz_to_matrix(0.4, 1.0, -0.3);
        let posed: Vec<[f64; 3]> = model
            .iter()
            .map(|&p| {
                let q: [f64; 3] = std::array::from_fn(|i| dot(r[i], p));
                [q[0] + 0.02, q[1], q[2] + 0.05]
            })
            .collect();
        let posed_normals: Vec<[f64; 3]> = model_normals
            .iter()
            .map(|&n| std::array::from_fn(|i| dot(r[i], n)))
            .collect();
        // The scene: the model's own points, and a slab hovering above part of it.
        let (slab, _) = three_boxes(1500, 2);
        let mut scene = posed.clone();
        scene.extend(slab.iter().map(|p| [p[0] + 0.04, p[1], 0.25 + 0.1 * p[2]]));
        let down = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        let cameras = [
            Camera::Pose {
                rotation: down,
                origin: [0.0, 0.0, 0.8],
                tan_half_fov: [0.5, 0.4],
            },
            Camera::Pose {
                rotation: down,
                origin: [0.5, 0.0, 0.8],
                tan_half_fov: [0.3, 0.3],
            },
            Camera::Position([0.6, -0.5, 0.3]),
            Camera::Stereo {
                rotation: [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
                origin: [-0.3, 0.1, 0.5],
                tan_half_fov: [0.6, 0.6],
                baseline: 0.2,
            },
        ];
        let maps = DepthMaps::new(&scene, &cameras, 0.004).unwrap();
        let fast = maps.visible(&posed, &posed_normals, 0.008);
        assert_eq!(fast, direct(&maps, &scene, &posed, &posed_normals, 0.008));
        let seen = fast.iter().filter(|&&v| v).count();
        assert!(
            seen > 100 && seen < posed.len() - 100,
            "{seen} of {}",
            posed.len()
        );
    }

    #[test]
    fn rejects_bad_input() {
        let scene = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        let above = Camera::Position([0.0, 0.0, 1.0]);
        assert!(DepthMaps::new(&[], &[above], 0.01).is_err());
        assert!(DepthMaps::new(&scene, &[], 0.01).is_err());
        assert!(DepthMaps::new(&scene, &[above], 0.0).is_err());
        let narrow = Camera::Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            origin: [0.0, 0.0, -1.0],
            tan_half_fov: [0.0, 0.5],
        };
        assert!(DepthMaps::new(&scene, &[narrow], 0.01).is_err());
        let no_baseline = Camera::Stereo {
            rotation: [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]],
            origin: [0.0, 0.0, 1.0],
            tan_half_fov: [0.5, 0.5],
            baseline: 0.0,
        };
        assert!(DepthMaps::new(&scene, &[no_baseline], 0.01).is_err());
    }

    #[test]
    fn dense_and_sparse_model_depths_agree() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut depth = ModelDepth::default();
        for _ in 0..500 {
            let pixel = [rng.gen_range(-20..20), rng.gen_range(-20..20)];
            depth.pixels.push(Some((pixel, rng.gen_range(0.5..1.5))));
            depth.pixels.push(None);
        }
        (depth.lo, depth.size) = ([-20, -20], [40, 40]);
        depth.bin(true);
        let dense: Vec<f64> = depth
            .pixels
            .iter()
            .flatten()
            .map(|&(p, _)| depth.nearest(p))
            .collect();
        depth.bin(false);
        let sparse: Vec<f64> = depth
            .pixels
            .iter()
            .flatten()
            .map(|&(p, _)| depth.nearest(p))
            .collect();
        assert_eq!(dense, sparse);
        assert!(!depth.sparse.is_empty() && depth.dense.is_empty());
    }

    #[test]
    fn a_stereo_camera_sees_what_both_its_views_see() {
        // A wall at x = 0.05 rising from the floor beside a low box: the right
        // view looks past the wall's top onto the box, the left one does not.
        let (model, normals) = three_boxes(2000, 3);
        let model: Vec<[f64; 3]> = model
            .iter()
            .map(|p| [p[0] * 0.3, p[1] * 0.3, p[2] * 0.1])
            .collect();
        let wall: Vec<[f64; 3]> = (0..4000)
            .map(|i| {
                [
                    0.05 + 0.001 * (i % 7) as f64,
                    -0.2 + 0.0001 * i as f64,
                    0.15,
                ]
            })
            .collect();
        let mut scene = model.clone();
        scene.extend(&wall);
        let down = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
        let mono = |x: f64| Camera::Pose {
            rotation: down,
            origin: [x, 0.0, 0.4],
            tan_half_fov: [1.0, 1.0],
        };
        let stereo = Camera::Stereo {
            rotation: down,
            origin: [-0.1, 0.0, 0.4],
            tan_half_fov: [1.0, 1.0],
            baseline: 0.3,
        };
        let seen = |camera: Camera| {
            DepthMaps::new(&scene, &[camera], 0.004)
                .unwrap()
                .visible(&model, &normals, 0.004)
        };
        let (left, right, both) = (seen(mono(-0.1)), seen(mono(0.2)), seen(stereo));
        let and: Vec<bool> = left.iter().zip(&right).map(|(a, b)| *a && *b).collect();
        assert_eq!(both, and);
        assert!(left != right, "the two views differ in this scene");
    }

    #[test]
    fn nothing_in_the_crop_band_is_visible() {
        // A camera above a gently sloping patch sees all of it; a crop band
        // across the middle hides that strip and nothing else. Facing away
        // from the camera, only the part below the band is visible.
        let model: Vec<[f64; 3]> = (0..400)
            .map(|i| {
                [
                    0.002 * (i % 20) as f64,
                    0.002 * (i / 20) as f64,
                    0.0001 * (i / 20) as f64,
                ]
            })
            .collect();
        let normals = vec![[0.0, 0.0, 1.0]; model.len()];
        let camera = [Camera::Position([0.02, 0.02, 0.5])];
        let maps = DepthMaps::new(&model, &camera, 0.002).unwrap();
        let all = maps.visible(&model, &normals, 0.004);
        assert!(all.iter().all(|&v| v));
        let (lo, hi) = (0.0005, 0.0012);
        let cropped = maps
            .clone()
            .with_crop_band(lo, hi)
            .unwrap()
            .visible(&model, &normals, 0.004);
        for (p, v) in model.iter().zip(&cropped) {
            assert_eq!(*v, p[2] < lo || p[2] >= hi, "{p:?}");
        }
        assert!(cropped.iter().filter(|&&v| !v).count() >= 100);
        let down = vec![[0.0, 0.0, -1.0]; model.len()];
        let sunk = maps
            .clone()
            .with_crop_band(lo, hi)
            .unwrap()
            .visible(&model, &down, 0.004);
        for (p, v) in model.iter().zip(&sunk) {
            assert_eq!(*v, p[2] < lo, "{p:?}");
        }
        assert!(maps.clone().with_crop_band(f64::NAN, 0.0).is_err());
        assert!(maps.with_crop_band(0.1, 0.0).is_err());
    }

    /// A camera at `origin` looking at `target`, 90 degrees wide.
    fn looking(origin: [f64; 3], target: [f64; 3]) -> Camera {
        let axes = axes_towards(origin, target);
        Camera::Pose {
            rotation: std::array::from_fn(|r| std::array::from_fn(|c| axes[c][r])),
            origin,
            tan_half_fov: [1.0, 1.0],
        }
    }

    /// Points every 2 mm over `x` by `y` at height `z`, less those `cut` names.
    fn plate(
        x: (f64, f64),
        y: (f64, f64),
        z: f64,
        cut: impl Fn(f64, f64) -> bool,
    ) -> Vec<[f64; 3]> {
        let steps = |(a, b): (f64, f64)| ((b - a) / 0.002).round() as usize;
        let mut points = Vec::new();
        for i in 0..=steps(x) {
            for j in 0..=steps(y) {
                let (px, py) = (x.0 + 0.002 * i as f64, y.0 + 0.002 * j as f64);
                if !cut(px, py) {
                    points.push([px, py, z]);
                }
            }
        }
        points
    }

    #[test]
    fn a_hole_the_sensor_left_sees_through_only_what_no_view_has_behind_a_surface() {
        // A box top with a patch the sensor did not measure, the table around
        // it less what that patch hid from the camera above.
        let patch = |x: f64, y: f64| (0.0..=0.02).contains(&x) && (0.0..=0.02).contains(&y);
        let top = plate((-0.05, 0.05), (-0.05, 0.05), 0.05, patch);
        let shadow =
            |x: f64, y: f64| (-0.002..=0.024).contains(&x) && (-0.002..=0.024).contains(&y);
        let table = plate((-0.15, 0.15), (-0.15, 0.15), 0.0, shadow);
        let cameras = [
            looking([0.0, 0.0, 0.5], [0.0, 0.0, 0.0]),
            looking([0.3, 0.0, 0.3], [0.0, 0.0, 0.03]),
        ];
        let plain = DepthMaps::new(&top, &cameras, 0.006).unwrap();
        let backed = plain.clone().with_backdrop(&table, &[]).unwrap();
        // Under the patch: through its hole from above, behind the measured
        // top from the side.
        let under_patch = [0.01, 0.01, 0.03];
        assert!(!plain.hidden(under_patch, 0.003));
        assert!(backed.hidden(under_patch, 0.003));
        // Over the patch the side view sees it in front of the top; over the
        // table both views see the table past it.
        assert!(!backed.hidden([0.01, 0.01, 0.1], 0.003));
        assert!(!backed.hidden([0.09, 0.0, 0.02], 0.003));
        let under_top = [-0.02, -0.02, 0.03];
        assert!(plain.hidden(under_top, 0.003) && backed.hidden(under_top, 0.003));
    }

    #[test]
    fn a_gap_between_the_scans_points_is_no_hole() {
        let above = [looking([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])];
        let backed = |cut: &dyn Fn(f64, f64) -> bool| {
            let top = plate((-0.05, 0.05), (-0.05, 0.05), 0.05, cut);
            DepthMaps::new(&top, &above, 0.006)
                .unwrap()
                .with_backdrop(&[], &[])
                .unwrap()
        };
        // Three by three points missing leave pixels among returns: the top
        // goes on there, and hides what is under it.
        let gap = backed(&|x, y| x.abs() <= 0.0021 && y.abs() <= 0.0021);
        assert!(gap.hidden([0.0, 0.0, 0.03], 0.003));
        // Two centimetres missing are a hole: with no view that has the point
        // behind a surface, it sees through.
        let hole = backed(&|x, y| x.abs() <= 0.01 && y.abs() <= 0.01);
        assert!(!hole.hidden([0.0, 0.0, 0.03], 0.003));
    }

    #[test]
    fn the_pixels_of_removed_points_are_no_holes() {
        let above = [looking([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])];
        let table = plate((-0.1, 0.1), (-0.1, 0.1), 0.0, |x, y| {
            x.abs() < 0.015 && y.abs() < 0.015
        });
        let target = plate((-0.01, 0.01), (-0.01, 0.01), 0.08, |_, _| false);
        let maps = DepthMaps::new(&table, &above, 0.006).unwrap();
        let is_hole = |m: &DepthMaps| {
            let frame = &m.cameras[0][0];
            frame.is_hole(frame.project([0.0, 0.0, 0.08], m.pixel).0)
        };
        assert!(is_hole(&maps.clone().with_backdrop(&[], &[]).unwrap()));
        assert!(!is_hole(&maps.clone().with_backdrop(&[], &target).unwrap()));
        assert!(!is_hole(&maps));
        assert!(maps
            .clone()
            .with_backdrop(&[[f64::NAN, 0.0, 0.0]], &[])
            .is_err());
        assert!(maps
            .with_backdrop(&[], &[[0.0, f64::INFINITY, 0.0]])
            .is_err());
    }
}

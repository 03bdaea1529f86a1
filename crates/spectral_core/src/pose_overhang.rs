//! Reverse evidence against a pose: scene surface that goes on past the
//! posed model's edge.
//!
//! The visible-surface score ([`crate::pose_score`]) asks whether the scene
//! explains the model. A small model laid on a face of a bigger object (a
//! sugar box in a corner of a cracker box, a tuna can on a potted meat can)
//! passes that test: every visible model point has the big face under it. The
//! scene says otherwise just past the model's edge, where the same face goes
//! on. A scene point *overhangs* the posed model when
//!
//! - it lies outside the model, past its sampling gaps: the nearest model
//!   point is at least the band's inner distance away, and
//! - the nearest model point whose normal agrees with the scene point's is
//!   within the band's outer distance (the model's own neighbourhood), with
//!   the scene point on its tangent plane (within a tolerance).
//!
//! Past an edge the nearest model point of all is as often on the face round
//! the corner as on the face the scene continues, hence the agreeing one.
//! The mean offset of the overhanging points from those model points, along
//! the faces, is returned too: a right pose slid along its own faces (which
//! point-to-plane ICP cannot see) is short of the scene by about twice it
//! less the band's inner distance.
//!
//! At the right pose the object's surface ends where the model's does, and a
//! neighbour touching it rarely continues its faces in the same plane with
//! the same normal.
//!
//! Only a face can be continued: the model must be flat behind the point
//! whose tangent plane is tested, away from the scene point (a model point
//! lies near its tangent plane `face_depth` back, with an agreeing normal).
//! On a curved part (a handle, a rim) the tangent plane says little about
//! where the surface would go on, and a neighbour it rests against lies close
//! to that plane for a centimetre past the contact.
//!
//! The evidence is the number of overhanging scene points relative to the
//! scene points the posed model explains: both are scene points, so the ratio
//! does not depend on the scan's density.

use rayon::prelude::*;

use crate::error::{Result, SpectralError};
use crate::icp::{validate_cloud, SceneIndex};
use crate::kdtree::KdTree;
use crate::rigid::{add, apply, dot, norm, rigid_parts, scale, sub, transpose, Transform};
use crate::voxel::VoxelGridSpec;

/// A model's surface indexed once in its own frame, for the overhang test of
/// many poses.
#[derive(Debug, Clone)]
pub struct ModelSurface {
    points: Vec<[f64; 3]>,
    normals: Vec<[f64; 3]>,
    tree: KdTree,
    centre: [f64; 3],
    radius: f64,
}

impl ModelSurface {
    /// Indexes a model cloud (its own frame; normals outward, any length but zero).
    ///
    /// Errors: empty, lengths differ, NaN or infinite values, a zero normal.
    pub fn new(points: &[[f64; 3]], normals: &[[f64; 3]]) -> Result<Self> {
        let normals = validate_cloud(points, normals, "model_points", "model_normals")?;
        let tree = KdTree::build(points)?;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let centre = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
        let radius = points
            .iter()
            .map(|p| norm(sub(*p, centre)))
            .fold(0.0, f64::max);
        Ok(Self {
            points: points.to_vec(),
            normals,
            tree,
            centre,
            radius,
        })
    }

    /// Number of model points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Always false: a model holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// What counts as overhanging and as explained (lengths in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverhangTest {
    /// A scene point this close to a model point, with an agreeing normal, is
    /// explained by the model.
    pub explained_distance: f64,
    /// Inner: least distance of an overhanging point to the nearest model
    /// point of all; outer: largest distance to the nearest model point with
    /// an agreeing normal, on whose tangent plane it must lie.
    pub band: (f64, f64),
    /// Largest distance of an overhanging point from the tangent plane.
    pub plane_tolerance: f64,
    /// Normals agree when their cosine is above this.
    pub normal_cos: f64,
    /// How far behind the tested model point, along its tangent plane, the
    /// model must still lie on that plane (within `plane_tolerance`, normal
    /// agreeing) for its face to count as continued.
    pub face_depth: f64,
}

impl OverhangTest {
    fn validate(&self) -> Result<()> {
        let length = |what: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SpectralError::OutOfRange {
                    what,
                    accepted: "a finite length > 0 (m)".into(),
                    got: v.to_string(),
                })
            }
        };
        length("explained_distance", self.explained_distance)?;
        length("plane_tolerance", self.plane_tolerance)?;
        length("band inner", self.band.0)?;
        length("face_depth", self.face_depth)?;
        if !(self.band.1.is_finite() && self.band.1 > self.band.0) {
            return Err(SpectralError::OutOfRange {
                what: "band outer",
                accepted: format!("a finite length > the inner one ({} m)", self.band.0),
                got: self.band.1.to_string(),
            });
        }
        if !(-1.0..=1.0).contains(&self.normal_cos) {
            return Err(SpectralError::OutOfRange {
                what: "normal_cos",
                accepted: "a cosine in [-1, 1]".into(),
                got: self.normal_cos.to_string(),
            });
        }
        Ok(())
    }
}

/// The overhang counts of one pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Overhang {
    /// Scene points that go on past the model's edge.
    pub overhanging: usize,
    /// Scene points the posed model explains.
    pub explained: usize,
    /// Mean offset (scene frame, m) of the overhanging points from the
    /// model's edge, along its faces: where the scene says the model should
    /// reach. Zero when nothing overhangs.
    pub reach: [f64; 3],
}

impl Overhang {
    /// Overhanging per explained scene point (0 when nothing is explained).
    pub fn fraction(&self) -> f64 {
        if self.explained == 0 {
            0.0
        } else {
            self.overhanging as f64 / self.explained as f64
        }
    }
}

/// The [`Overhang`] of each of `transforms` (`T_scene_model`) of `model`
/// against `scene`, in parallel over the poses.
///
/// Errors: a bad [`OverhangTest`], a transform that is not rigid.
pub fn surface_overhang(
    scene: &SceneIndex,
    model: &ModelSurface,
    transforms: &[Transform],
    test: &OverhangTest,
) -> Result<Vec<Overhang>> {
    test.validate()?;
    let parts = transforms
        .iter()
        .map(|t| rigid_parts(t, "transforms"))
        .collect::<Result<Vec<_>>>()?;
    let ball = model.radius + test.band.1;
    let near_model = NearModel::new(&model.points, test.band.1)?;
    Ok(parts
        .par_iter()
        .map(|(rotation, translation)| {
            let centre = add(apply(rotation, model.centre), *translation);
            let inverse = transpose(rotation);
            let mut counts = Overhang::default();
            let mut near = Vec::new();
            scene
                .tree()
                .within_radius_unordered(centre, ball, &mut near);
            let mut reach = [0.0; 3];
            for nb in near {
                // Into the model frame: the rotation's transpose undoes it.
                let q = apply(&inverse, sub(scene.points()[nb.index], *translation));
                // Most points of the ball are far from the surface: a grid
                // lookup rules them out before the (bounded) tree search.
                if !near_model.may_hold(q) {
                    continue;
                }
                let n = apply(&inverse, scene.normals()[nb.index]);
                let Some(nearest) = model.tree.nearest_within(q, test.band.1) else {
                    continue;
                };
                let distance = nearest.dist_sq.sqrt();
                if distance <= test.explained_distance {
                    if dot(n, model.normals[nearest.index]) > test.normal_cos {
                        counts.explained += 1;
                    }
                    continue;
                }
                if distance < test.band.0 {
                    continue;
                }
                // Against the nearest agreeing model point (see the module
                // documentation; a scanned face a millimetre below the model's
                // puts the nearest of all round the corner every time). Not
                // any agreeing one: on a rounded edge some tangent plane
                // passes near every point hovering over it.
                let agreeing = model.tree.nearest_within_where(q, test.band.1, |i| {
                    dot(n, model.normals[i]) > test.normal_cos
                });
                let Some(e) = agreeing else {
                    continue;
                };
                let (m, n_model) = (model.points[e.index], model.normals[e.index]);
                let off_plane = dot(sub(q, m), n_model);
                // Never nearer than the nearest of all, so past the inner band.
                if off_plane.abs() > test.plane_tolerance {
                    continue;
                }
                let along = sub(sub(q, m), scale(n_model, off_plane));
                let behind = sub(m, scale(along, test.face_depth / norm(along).max(1e-12)));
                let face_goes_back = model.tree.any_within(behind, test.plane_tolerance, |i| {
                    dot(n_model, model.normals[i]) > test.normal_cos
                });
                if face_goes_back {
                    counts.overhanging += 1;
                    reach = add(reach, along);
                }
            }
            if counts.overhanging > 0 {
                counts.reach = apply(rotation, scale(reach, 1.0 / counts.overhanging as f64));
            }
            counts
        })
        .collect())
}

/// The cells (model frame, edge `reach`) that may hold a point within
/// `reach` of some model point: those of the model's points and their 26
/// neighbours. A point farther than one cell from every model point's cell is
/// more than `reach` away along some axis.
struct NearModel {
    grid: VoxelGridSpec,
    marked: Vec<bool>,
}

impl NearModel {
    fn new(points: &[[f64; 3]], reach: f64) -> Result<Self> {
        // One empty cell on every side: the neighbours of an occupied cell
        // are in the grid.
        let grid = VoxelGridSpec::covering(points, reach, 1)?;
        let mut occupied = vec![false; grid.len()];
        for p in points {
            if let Some(c) = grid.cell_of(*p) {
                occupied[grid.linear_index(c)] = true;
            }
        }
        let mut marked = vec![false; grid.len()];
        let [nx, ny, nz] = grid.shape;
        // Every occupied cell, the outermost too: rounding can put a point
        // on the grid's lowest face in the padding cell.
        let around = |c: usize, n: usize| c.saturating_sub(1)..=(c + 1).min(n - 1);
        for x in 0..nx {
            for y in 0..ny {
                for z in 0..nz {
                    if !occupied[grid.linear_index([x, y, z])] {
                        continue;
                    }
                    for i in around(x, nx) {
                        for j in around(y, ny) {
                            for k in around(z, nz) {
                                marked[grid.linear_index([i, j, k])] = true;
                            }
                        }
                    }
                }
            }
        }
        Ok(Self { grid, marked })
    }

    /// False only where no model point can be within `reach` of `q`.
    fn may_hold(&self, q: [f64; 3]) -> bool {
        self.grid
            .cell_of(q)
            .is_some_and(|c| self.marked[self.grid.linear_index(c)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_shapes::*;

    const TEST: OverhangTest = OverhangTest {
        explained_distance: 0.002,
        band: (0.005, 0.015),
        plane_tolerance: 0.0025,
        normal_cos: 0.95,
        face_depth: 0.008,
    };

    /// A small box (8 x 6 x 4 cm) as the model.
    fn small_box() -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        box_surface([-0.04, -0.03, -0.02], [0.04, 0.03, 0.02], 6000, 1)
    }

    fn overhang_of(scene: (Vec<[f64; 3]>, Vec<[f64; 3]>), pose: Transform) -> Overhang {
        let (points, normals) = small_box();
        let model = ModelSurface::new(&points, &normals).unwrap();
        let index = SceneIndex::new(&scene.0, &scene.1).unwrap();
        surface_overhang(&index, &model, &[pose], &TEST).unwrap()[0]
    }

    #[test]
    fn the_object_itself_does_not_overhang() {
        let pose = pose([0.3, 1.0, -0.2], 35.0, [0.1, 0.2, 0.5]);
        let (points, normals) = small_box();
        let scene = transform_cloud(&pose, &points, &normals, 0.0003, 2);
        let counts = overhang_of(scene, pose);
        assert!(counts.explained > 3000, "{counts:?}");
        assert_eq!(counts.overhanging, 0, "{counts:?}");
        assert_eq!(counts.reach, [0.0; 3], "{counts:?}");
    }

    #[test]
    fn a_model_laid_in_the_corner_of_a_bigger_box_overhangs() {
        // The big box's corner coincides with the small one's: three faces
        // of the model lie on the big faces, which go on past its edges.
        let big = box_surface([-0.04, -0.03, -0.02], [0.16, 0.12, 0.08], 40000, 3);
        let counts = overhang_of(big, pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]));
        assert!(counts.explained > 1000, "{counts:?}");
        assert!(counts.fraction() > 0.02, "{counts:?}");
    }

    #[test]
    fn a_bigger_box_a_millimetre_inside_the_model_still_overhangs() {
        // Scanned faces lie a little off the model's: past the edge, the
        // nearest model point is then on the face round the corner.
        let big = box_surface([-0.039, -0.029, -0.019], [0.159, 0.119, 0.079], 40000, 3);
        let counts = overhang_of(big, pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]));
        assert!(counts.fraction() > 0.02, "{counts:?}");
    }

    #[test]
    fn the_reach_points_to_where_a_slid_model_should_be() {
        // The object is the model shifted 8 mm along x, turned and placed:
        // its faces go on past the posed model's +x edges.
        let place = pose([0.2, -0.4, 0.9], 50.0, [0.3, 0.1, 0.6]);
        let (points, normals) = small_box();
        let slid = pose([0.0, 0.0, 1.0], 0.0, [0.008, 0.0, 0.0]);
        let object = mul(&place, &slid);
        let scene = transform_cloud(&object, &points, &normals, 0.0, 4);
        let counts = overhang_of(scene, place);
        assert!(counts.overhanging > 0, "{counts:?}");
        let along_x = apply(&rigid_parts(&place, "place").unwrap().0, [1.0, 0.0, 0.0]);
        // Overhanging points spread from the band's inner 5 mm to the 8 mm
        // slide: their mean reach is about 6.5 mm.
        let reach = counts.reach;
        assert!((dot(reach, along_x) - 0.0065).abs() < 0.001, "{counts:?}");
        assert!(
            norm(sub(reach, scale(along_x, dot(reach, along_x)))) < 0.002,
            "{counts:?}"
        );
    }

    #[test]
    fn a_table_under_the_object_does_not_overhang() {
        // The table's normal is square to the side walls and opposite to the bottom's.
        let (mut points, mut normals) = small_box();
        for i in 0..200 {
            for j in 0..200 {
                points.push([-0.2 + 0.002 * i as f64, -0.2 + 0.002 * j as f64, -0.02]);
                normals.push([0.0, 0.0, 1.0]);
            }
        }
        let counts = overhang_of((points, normals), pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]));
        assert_eq!(counts.overhanging, 0, "{counts:?}");
    }

    #[test]
    fn slabs_flush_with_a_thin_bar_do_not_overhang_it() {
        // A bar 4 mm wide lies in a slot between two slabs whose tops are
        // flush with its top. The slabs go on in the plane of its top face,
        // but that face is too narrow to be continued: 8 mm behind its edge
        // there is no bar, and the bar fits anywhere along the slot.
        let (bar_points, bar_normals) =
            box_surface([-0.05, -0.002, -0.004], [0.05, 0.002, 0.0], 8000, 5);
        let (mut points, mut normals) = (bar_points.clone(), bar_normals.clone());
        for i in -50..=50 {
            for j in 0..=25 {
                for side in [-1.0, 1.0] {
                    points.push([0.001 * i as f64, side * (0.005 + 0.001 * j as f64), 0.0]);
                    normals.push([0.0, 0.0, 1.0]);
                }
            }
        }
        let model = ModelSurface::new(&bar_points, &bar_normals).unwrap();
        let index = SceneIndex::new(&points, &normals).unwrap();
        let identity = pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]);
        let count = |face_depth: f64| {
            let test = OverhangTest { face_depth, ..TEST };
            surface_overhang(&index, &model, &[identity], &test).unwrap()[0]
        };
        // Looking no distance behind the edge, the slabs would count.
        let tangent_plane_only = count(1e-6);
        assert!(
            tangent_plane_only.overhanging > 500,
            "{tangent_plane_only:?}"
        );
        let counts = count(TEST.face_depth);
        assert!(counts.explained > 1000, "{counts:?}");
        assert_eq!(counts.overhanging, 0, "{counts:?}");
    }

    #[test]
    fn the_near_model_grid_never_rules_out_a_point_within_reach() {
        let (points, _) = small_box();
        let reach = 0.015;
        let grid = NearModel::new(&points, reach).unwrap();
        let tree = KdTree::build(&points).unwrap();
        let mut ruled_out = 0;
        for i in 0..40 {
            for j in 0..40 {
                for k in 0..40 {
                    let q = [
                        -0.08 + 0.004 * i as f64,
                        -0.08 + 0.004 * j as f64,
                        -0.08 + 0.004 * k as f64,
                    ];
                    let near = tree.nearest_within(q, reach).is_some();
                    assert!(!near || grid.may_hold(q), "{q:?}");
                    ruled_out += usize::from(!grid.may_hold(q));
                }
            }
        }
        assert!(ruled_out > 20000, "{ruled_out}");
    }

    #[test]
    fn the_near_model_grid_holds_points_near_the_models_lowest_face() {
        // A square patch at x = -4 cm and cells of 2 cm: (x - origin) / cell
        // rounds to just below 1, so the patch's points fall in the padding
        // cell along x.
        let reach = 0.02;
        let patch: Vec<[f64; 3]> = (0..31)
            .flat_map(|j| {
                (0..31).map(move |k| [-0.04, -0.03 + 0.002 * j as f64, -0.03 + 0.002 * k as f64])
            })
            .collect();
        let grid = NearModel::new(&patch, reach).unwrap();
        for q in [[-0.05, 0.0, 0.0], [-0.03, 0.01, -0.01], [-0.04, 0.03, 0.03]] {
            assert!(grid.may_hold(q), "{q:?}");
        }
    }

    #[test]
    fn bad_tests_and_poses_are_refused() {
        let (points, normals) = small_box();
        let model = ModelSurface::new(&points, &normals).unwrap();
        let index = SceneIndex::new(&points, &normals).unwrap();
        let identity = pose([0.0, 0.0, 1.0], 0.0, [0.0; 3]);
        for bad in [
            OverhangTest {
                band: (0.01, 0.005),
                ..TEST
            },
            OverhangTest {
                plane_tolerance: 0.0,
                ..TEST
            },
            OverhangTest {
                normal_cos: 1.5,
                ..TEST
            },
            OverhangTest {
                face_depth: -0.001,
                ..TEST
            },
            OverhangTest {
                explained_distance: f64::NAN,
                ..TEST
            },
        ] {
            assert!(surface_overhang(&index, &model, &[identity], &bad).is_err());
        }
        let mut sheared = identity;
        sheared[0][1] = 0.5;
        assert!(surface_overhang(&index, &model, &[sheared], &TEST).is_err());
        assert!(ModelSurface::new(&[], &[]).is_err());
    }
}

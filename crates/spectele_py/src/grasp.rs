//! Bindings of the grasp planner: plan grasps for an object region in a scene,
//! and check one grasp against a scene (the reference collision test).

use numpy::{IntoPyArray, PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spectral_core::grasp::{
    check_grasp as core_check_grasp, plan_grasps_among as core_plan_grasps, CollisionModel,
    GraspOptions, ParallelJawGripper, PointKind, TablePlane,
};
use spectral_core::SpectralError;

use crate::convert::{optional_triples, triples};
use crate::errors::{run_released, to_py_err};

/// Gripper dimensions as passed from Python: (max_opening, min_opening,
/// pad_length, pad_width, pad_thickness, (palm_x, palm_y, palm_z)).
type GripperTuple = (f64, f64, f64, f64, f64, (f64, f64, f64));
/// Table as passed from Python: (unit normal, offset).
type TableTuple = ((f64, f64, f64), f64);

/// (poses (N,4,4), widths (N,), scores (N,), contacts (N,2,3), normals (N,2,3), reason, stats).
type PlanTuple<'py> = (
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray3<f64>>,
    Bound<'py, PyArray3<f64>>,
    Option<String>,
    Bound<'py, PyDict>,
);

fn gripper_of(py: Python<'_>, g: GripperTuple) -> PyResult<ParallelJawGripper> {
    let (max_opening, min_opening, pad_length, pad_width, pad_thickness, (px, py_, pz)) = g;
    let gripper = ParallelJawGripper {
        max_opening,
        min_opening,
        pad_length,
        pad_width,
        pad_thickness,
        palm_size: [px, py_, pz],
    };
    gripper.validate().map_err(|e| to_py_err(py, e))?;
    Ok(gripper)
}

fn table_of(py: Python<'_>, table: Option<TableTuple>) -> PyResult<Option<TablePlane>> {
    table
        .map(|((x, y, z), offset)| TablePlane::new([x, y, z], offset).map_err(|e| to_py_err(py, e)))
        .transpose()
}

/// Plans the grasps of an object region in a scene (see `spectele.plan_grasps`);
/// `obstacle_points` block the hand but are never contacts.
#[pyfunction]
#[pyo3(signature = (
    object_points, object_normals, scene_points, gripper, table=None, *, bandwidth=16,
    correlation_threshold=0.5, rotations_about_axis=24, friction=0.5, slide_step=0.002,
    max_slides=20, max_side_slides=3, pad_margin=0.002, palm_clearance=0.005, contact_tolerance=0.001, pregrasp_margin=0.01,
    min_pregrasp_margin=0.002, approach_distance=0.1, foreign_clearance=0.002, occluded_clearance=0.0045, table_clearance=0.005, reject_foreign_between_pads=true, object_tolerance=0.002,
    locomo_radius=0.008, locomo_sigma=0.3, merge_distance=0.002, merge_angle=0.08726646259971647,
    collision_cell=0.004, com_sigma=0.05, approach_weight=1.0, centring_weight=1.0,
    seen_contact=Some(0.004), max_grasps=0, obstacle_points=None
))]
#[allow(clippy::too_many_arguments)]
pub fn plan_grasps<'py>(
    py: Python<'py>,
    object_points: PyReadonlyArray2<'py, f64>,
    object_normals: PyReadonlyArray2<'py, f64>,
    scene_points: Option<PyReadonlyArray2<'py, f64>>,
    gripper: GripperTuple,
    table: Option<TableTuple>,
    bandwidth: usize,
    correlation_threshold: f64,
    rotations_about_axis: usize,
    friction: f64,
    slide_step: f64,
    max_slides: usize,
    max_side_slides: usize,
    pad_margin: f64,
    palm_clearance: f64,
    contact_tolerance: f64,
    pregrasp_margin: f64,
    min_pregrasp_margin: f64,
    approach_distance: f64,
    foreign_clearance: f64,
    occluded_clearance: f64,
    table_clearance: f64,
    reject_foreign_between_pads: bool,
    object_tolerance: f64,
    locomo_radius: f64,
    locomo_sigma: f64,
    merge_distance: f64,
    merge_angle: f64,
    collision_cell: f64,
    com_sigma: f64,
    approach_weight: f64,
    centring_weight: f64,
    seen_contact: Option<f64>,
    max_grasps: usize,
    obstacle_points: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<PlanTuple<'py>> {
    let points = triples(py, &object_points, "object points")?;
    let normals = triples(py, &object_normals, "object normals")?;
    let scene = optional_triples(py, scene_points.as_ref(), "scene points")?;
    let obstacles =
        optional_triples(py, obstacle_points.as_ref(), "obstacle points")?.unwrap_or_default();
    let gripper = gripper_of(py, gripper)?;
    let options = GraspOptions {
        bandwidth,
        correlation_threshold,
        rotations_about_axis,
        friction,
        slide_step,
        max_slides,
        max_side_slides,
        pad_margin,
        palm_clearance,
        contact_tolerance,
        pregrasp_margin,
        min_pregrasp_margin,
        approach_distance,
        foreign_clearance,
        occluded_clearance,
        table: table_of(py, table)?,
        table_clearance,
        reject_foreign_between_pads,
        object_tolerance,
        locomo_radius,
        locomo_sigma,
        merge_distance,
        merge_angle,
        collision_cell,
        com_sigma,
        approach_weight,
        centring_weight,
        seen_contact,
        max_grasps,
    };
    let plan = run_released(py, || {
        core_plan_grasps(
            &points,
            &normals,
            scene.as_deref(),
            &obstacles,
            &gripper,
            &options,
        )
    })?;
    let n = plan.grasps.len();
    let mut poses = Vec::with_capacity(16 * n);
    let mut contacts = Vec::with_capacity(6 * n);
    let mut contact_normals = Vec::with_capacity(6 * n);
    for g in &plan.grasps {
        poses.extend(g.pose().into_iter().flatten());
        contacts.extend(g.contacts.iter().flatten());
        contact_normals.extend(g.normals.iter().flatten());
    }
    let widths: Vec<f64> = plan.grasps.iter().map(|g| g.width).collect();
    let scores: Vec<f64> = plan.grasps.iter().map(|g| g.score).collect();
    let stats = PyDict::new(py);
    let s = &plan.stats;
    for (key, value) in [
        ("scene_points", s.scene_points),
        ("cell_pairs", s.cell_pairs),
        ("orientations", s.orientations),
        ("contact_pairs", s.contact_pairs),
        ("candidates", s.candidates),
        ("collision_free", s.collision_free),
        ("merged", s.merged),
        ("seen_contact", s.seen_contact),
    ] {
        stats.set_item(key, value)?;
    }
    stats.set_item("rejected_table", s.rejected[0])?;
    stats.set_item("rejected_finger", s.rejected[1])?;
    stats.set_item("rejected_palm", s.rejected[2])?;
    stats.set_item("rejected_foreign", s.rejected[3])?;
    stats.set_item("unsettled_no_contact", s.unsettled[0])?;
    stats.set_item("unsettled_width", s.unsettled[1])?;
    stats.set_item("unsettled_patch", s.unsettled[2])?;
    stats.set_item("unsettled_force_closure", s.unsettled[3])?;
    Ok((
        poses.into_pyarray(py).reshape([n, 4, 4])?,
        widths.into_pyarray(py),
        scores.into_pyarray(py),
        contacts.into_pyarray(py).reshape([n, 2, 3])?,
        contact_normals.into_pyarray(py).reshape([n, 2, 3])?,
        plan.reason,
        stats,
    ))
}

/// Which parts of a grasp collide with the scene: (palm, finger 0, finger 1,
/// foreign points between the pads, table). `occluded_points` are samples of
/// unseen space (None: none).
#[pyfunction]
#[pyo3(signature = (
    scene_points, pose, width, gripper, table=None, occluded_points=None, *,
    contact_tolerance=0.001, pregrasp_margin=0.01, min_pregrasp_margin=0.002, approach_distance=0.1,
    occluded_clearance=0.0045
))]
#[allow(clippy::too_many_arguments)]
pub fn check_grasp<'py>(
    py: Python<'py>,
    scene_points: PyReadonlyArray2<'py, f64>,
    pose: PyReadonlyArray2<'py, f64>,
    width: f64,
    gripper: GripperTuple,
    table: Option<TableTuple>,
    occluded_points: Option<PyReadonlyArray2<'py, f64>>,
    contact_tolerance: f64,
    pregrasp_margin: f64,
    min_pregrasp_margin: f64,
    approach_distance: f64,
    occluded_clearance: f64,
) -> PyResult<(bool, bool, bool, bool, bool)> {
    let mut scene = triples(py, &scene_points, "scene points")?;
    let occluded_rows =
        optional_triples(py, occluded_points.as_ref(), "occluded points")?.unwrap_or_default();
    let mut kinds = vec![PointKind::Object; scene.len()];
    kinds.extend(std::iter::repeat_n(
        PointKind::Occluded,
        occluded_rows.len(),
    ));
    scene.extend(occluded_rows);
    let view = pose.as_array();
    if view.shape() != [4, 4] {
        return Err(to_py_err(
            py,
            SpectralError::ShapeMismatch {
                what: "pose",
                expected: "(4, 4)".into(),
                got: format!("{:?}", view.shape()),
            },
        ));
    }
    let axes = [0, 1, 2].map(|c| [view[[0, c]], view[[1, c]], view[[2, c]]]);
    let tcp = [view[[0, 3]], view[[1, 3]], view[[2, 3]]];
    let model = CollisionModel {
        gripper: gripper_of(py, gripper)?,
        contact_tolerance,
        pregrasp_margin,
        min_pregrasp_margin,
        approach_distance,
        // Every point here is the scene's or unseen space: none is another object's.
        foreign_clearance: 0.0,
        occluded_clearance,
        table: table_of(py, table)?,
    };
    let report = run_released(py, || {
        model.validate()?;
        if !spectral_core::grasp::grasp_collision::is_frame(&axes) {
            return Err(SpectralError::OutOfRange {
                what: "pose",
                accepted: "a rigid transform (orthonormal, right-handed rotation)".into(),
                got: format!("{axes:?}"),
            });
        }
        Ok(core_check_grasp(
            &model,
            &scene,
            Some(&kinds),
            &axes,
            tcp,
            width,
        ))
    })?;
    Ok((
        report.palm,
        report.fingers[0],
        report.fingers[1],
        report.foreign_between_pads,
        report.table,
    ))
}

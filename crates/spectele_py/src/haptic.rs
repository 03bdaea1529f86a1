//! Bindings of the haptic loop: grasp re-ranking over an indexed grasp set,
//! the controller stepped in lockstep with a simulation, and the real-time
//! loop on its own thread (which never takes the GIL).

use std::sync::{Arc, Mutex};

use haptic_loop::config::Config;
use haptic_loop::controller::{Controller, Mode};
use haptic_loop::device::{DeviceSample, RobotSample};
use haptic_loop::engine::Inputs;
use haptic_loop::path::ReferencePath;
use haptic_loop::pose::{isometries_from_flat, isometry_from_matrix, Twist, Wrench};
use haptic_loop::rerank::{GraspSet, Reranker};
use haptic_loop::runner::RunningLoop;
use haptic_loop::HapticError;
use nalgebra::{Isometry3, Vector3};
use numpy::PyUntypedArrayMethods;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use crate::errors::{haptic_to_py_err, run_released};

fn shape_error(what: &'static str, expected: &str, got: &[usize]) -> HapticError {
    HapticError::ShapeMismatch {
        what,
        expected: expected.into(),
        got: format!("{got:?}"),
    }
}

fn pose(
    py: Python<'_>,
    a: &PyReadonlyArray2<'_, f64>,
    what: &'static str,
) -> PyResult<Isometry3<f64>> {
    if a.shape() != [4, 4] {
        return Err(haptic_to_py_err(py, shape_error(what, "(4, 4)", a.shape())));
    }
    let v = a.as_array();
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = v[[i, j]];
        }
    }
    isometry_from_matrix(&m, what, 0).map_err(|e| haptic_to_py_err(py, e))
}

fn pose_stack(
    py: Python<'_>,
    a: &PyReadonlyArray3<'_, f64>,
    what: &'static str,
) -> PyResult<Vec<Isometry3<f64>>> {
    let s = a.shape();
    if s[1] != 4 || s[2] != 4 {
        return Err(haptic_to_py_err(py, shape_error(what, "(N, 4, 4)", s)));
    }
    let flat: Vec<f64> = a.as_array().iter().copied().collect();
    run_released(py, || isometries_from_flat(&flat, what))
}

fn twist(py: Python<'_>, a: &PyReadonlyArray1<'_, f64>, what: &'static str) -> PyResult<Twist> {
    let v = a.as_slice()?;
    if v.len() != 6 {
        return Err(haptic_to_py_err(py, shape_error(what, "(6,)", a.shape())));
    }
    let t = Twist::new(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    );
    if !t.is_finite() {
        return Err(haptic_to_py_err(
            py,
            HapticError::NonFinite { what, index: 0 },
        ));
    }
    Ok(t)
}

fn wrench_array<'py>(py: Python<'py>, w: &Wrench) -> Bound<'py, PyArray1<f64>> {
    let (f, t) = (w.force, w.torque);
    vec![f.x, f.y, f.z, t.x, t.y, t.z].into_pyarray(py)
}

fn mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Bilateral => "bilateral",
        Mode::Assisted => "assisted",
        Mode::Safe => "safe",
    }
}

fn config(py: Python<'_>, json: &str) -> PyResult<Config> {
    Config::from_json(json).map_err(|e| haptic_to_py_err(py, e))
}

/// A grasp set indexed by position (kd-tree), for re-ranking.
#[pyclass(name = "GraspIndex", module = "spectele._core", frozen)]
pub struct GraspIndex {
    inner: Arc<GraspSet>,
}

/// (indices, updated scores r_i', distances d_r), best first.
type Ranked<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

#[pymethods]
impl GraspIndex {
    #[new]
    fn new(
        py: Python<'_>,
        poses: PyReadonlyArray3<'_, f64>,
        scores: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Self> {
        let poses = pose_stack(py, &poses, "grasp poses")?;
        let scores = scores.as_slice()?.to_vec();
        let inner = run_released(py, || GraspSet::new(&poses, &scores))?;
        Ok(Self {
            inner: Arc::new(inner),
        })
    }

    /// Eq. re_ranking among the `k` grasps nearest to `T_world_hand`.
    #[allow(non_snake_case)]
    fn rerank<'py>(
        &self,
        py: Python<'py>,
        T_world_hand: PyReadonlyArray2<'py, f64>,
        k: usize,
    ) -> PyResult<Ranked<'py>> {
        let hand = pose(py, &T_world_hand, "T_world_hand")?;
        let set = self.inner.clone();
        let ranked = run_released(py, move || {
            let mut r = Reranker::new(k)?;
            Ok::<_, haptic_loop::HapticError>(r.rerank(&set, &hand).to_vec())
        })?;
        Ok((
            ranked
                .iter()
                .map(|g| g.index as i64)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            ranked
                .iter()
                .map(|g| g.score)
                .collect::<Vec<_>>()
                .into_pyarray(py),
            ranked
                .iter()
                .map(|g| g.distance)
                .collect::<Vec<_>>()
                .into_pyarray(py),
        ))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

/// (device wrench, robot wrench, mode, best grasp or -1, its score, path parameter or NaN).
type StepTuple<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    &'static str,
    i64,
    f64,
    f64,
);

/// The controller of one tick, stepped by the caller (lockstep with a simulation).
#[pyclass(name = "HapticController", module = "spectele._core")]
pub struct HapticController {
    controller: Controller,
    grasps: Option<Arc<GraspSet>>,
    path: Option<ReferencePath>,
}

#[pymethods]
impl HapticController {
    #[new]
    fn new(py: Python<'_>, config_json: &str) -> PyResult<Self> {
        let c = config(py, config_json)?;
        let mut controller = c
            .controller()
            .and_then(Controller::new)
            .map_err(|e| haptic_to_py_err(py, e))?;
        controller.set_guidance(c.guidance);
        Ok(Self {
            controller,
            grasps: None,
            path: None,
        })
    }

    fn set_grasps(&mut self, index: &GraspIndex) {
        self.grasps = Some(index.inner.clone());
    }

    fn clear_grasps(&mut self) {
        self.grasps = None;
    }

    fn set_path(&mut self, py: Python<'_>, waypoints: PyReadonlyArray3<'_, f64>) -> PyResult<()> {
        let poses = pose_stack(py, &waypoints, "path waypoints")?;
        self.path = Some(ReferencePath::new(&poses).map_err(|e| haptic_to_py_err(py, e))?);
        Ok(())
    }

    fn clear_path(&mut self) {
        self.path = None;
    }

    #[getter]
    fn get_guidance(&self) -> bool {
        self.controller.guidance()
    }

    #[setter]
    fn set_guidance(&mut self, on: bool) {
        self.controller.set_guidance(on);
    }

    #[getter]
    fn passivity_energy(&self) -> Option<f64> {
        self.controller.passivity_energy()
    }

    /// One tick from the device handle pose and twist (device base frame)
    /// and the robot end-effector pose and twist (world frame).
    #[allow(non_snake_case)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        T_base_handle: PyReadonlyArray2<'py, f64>,
        device_twist: PyReadonlyArray1<'py, f64>,
        T_world_ee: PyReadonlyArray2<'py, f64>,
        robot_twist: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<StepTuple<'py>> {
        let device = DeviceSample {
            pose: pose(py, &T_base_handle, "T_base_handle")?,
            twist: twist(py, &device_twist, "device_twist")?,
            buttons: 0,
            stamp_ns: 1,
        };
        let robot = RobotSample {
            pose: pose(py, &T_world_ee, "T_world_ee")?,
            twist: twist(py, &robot_twist, "robot_twist")?,
            stamp_ns: 1,
            ..RobotSample::default()
        };
        let out = self
            .controller
            .step(&device, &robot, self.grasps.as_deref(), self.path.as_ref());
        let (best, score) = out
            .best_grasp
            .map(|g| (g.index as i64, g.score))
            .unwrap_or((-1, f64::NAN));
        Ok((
            wrench_array(py, &out.device_wrench),
            wrench_array(py, &out.robot_wrench),
            mode_name(out.mode),
            best,
            score,
            out.path_point.map(|p| p.s).unwrap_or(f64::NAN),
        ))
    }
}

/// The real-time loop on its own native thread.
#[pyclass(name = "HapticLoop", module = "spectele._core", frozen)]
pub struct HapticLoop {
    config: Config,
    inputs: Arc<Inputs>,
    running: Mutex<Option<RunningLoop>>,
    grasps: Mutex<Option<Arc<GraspSet>>>,
    path: Mutex<Option<ReferencePath>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

#[pymethods]
impl HapticLoop {
    #[new]
    fn new(py: Python<'_>, config_json: &str) -> PyResult<Self> {
        let config = config(py, config_json)?;
        // check everything the start will need, so that errors come here
        config.engine().map_err(|e| haptic_to_py_err(py, e))?;
        let inputs = Arc::new(Inputs::default());
        inputs
            .guidance
            .store(config.guidance, std::sync::atomic::Ordering::Relaxed);
        Ok(Self {
            config,
            inputs,
            running: Mutex::new(None),
            grasps: Mutex::new(None),
            path: Mutex::new(None),
        })
    }

    /// Starts the loop thread (an error if it runs already).
    fn start(&self, py: Python<'_>) -> PyResult<()> {
        let mut running = lock(&self.running);
        if running.as_ref().is_some_and(|l| l.is_running()) {
            return Err(haptic_to_py_err(
                py,
                HapticError::State("the haptic loop is already running; stop() it first".into()),
            ));
        }
        if let Some(mut old) = running.take() {
            py.allow_threads(|| old.stop());
        }
        let (engine, settings) = self
            .config
            .engine_with(self.inputs.clone())
            .map_err(|e| haptic_to_py_err(py, e))?;
        self.inputs.grasps.post(lock(&self.grasps).clone());
        self.inputs.path.post(lock(&self.path).clone());
        let start = self.config.sim_start_pose();
        let config = &self.config;
        let lp = run_released(py, || {
            let device = config.device_backend(start)?;
            let robot = config.robot_backend(start)?;
            RunningLoop::start(settings, engine, device, robot)
        })?;
        *running = Some(lp);
        Ok(())
    }

    /// Stops the loop (commanding the safe state) and returns the final
    /// statistics as JSON; "{}" if it never ran.
    fn stop(&self, py: Python<'_>) -> String {
        let mut running = lock(&self.running);
        match running.as_mut() {
            Some(lp) => py.allow_threads(|| lp.stop().to_json()),
            None => "{}".into(),
        }
    }

    #[getter]
    fn running(&self) -> bool {
        lock(&self.running).as_ref().is_some_and(|l| l.is_running())
    }

    fn set_grasps(&self, index: &GraspIndex) {
        *lock(&self.grasps) = Some(index.inner.clone());
        self.inputs.grasps.post(Some(index.inner.clone()));
    }

    fn clear_grasps(&self) {
        *lock(&self.grasps) = None;
        self.inputs.grasps.post(None);
    }

    fn set_path(&self, py: Python<'_>, waypoints: PyReadonlyArray3<'_, f64>) -> PyResult<()> {
        let poses = pose_stack(py, &waypoints, "path waypoints")?;
        let path = ReferencePath::new(&poses).map_err(|e| haptic_to_py_err(py, e))?;
        *lock(&self.path) = Some(path.clone());
        self.inputs.path.post(Some(path));
        Ok(())
    }

    fn clear_path(&self) {
        *lock(&self.path) = None;
        self.inputs.path.post(None);
    }

    #[getter]
    fn get_guidance(&self) -> bool {
        self.inputs
            .guidance
            .load(std::sync::atomic::Ordering::Relaxed)
    }

    #[setter]
    fn set_guidance(&self, on: bool) {
        self.inputs
            .guidance
            .store(on, std::sync::atomic::Ordering::Relaxed);
    }

    /// Statistics so far as JSON, with the loop's current mode, best grasp
    /// (-1: none), its score and the path parameter (NaN: none) in a tuple.
    fn statistics(&self) -> (String, &'static str, i64, f64, f64) {
        use std::sync::atomic::Ordering::Relaxed;
        let running = lock(&self.running);
        match running.as_ref() {
            Some(lp) => {
                let s = lp.stats();
                let mode = ["bilateral", "assisted", "safe"][s.mode.load(Relaxed).min(2) as usize];
                let best = s.best_grasp.load(Relaxed) as i64 - 1;
                let score = if best >= 0 {
                    f64::from_bits(s.best_score_bits.load(Relaxed))
                } else {
                    f64::NAN
                };
                (
                    lp.summary().to_json(),
                    mode,
                    best,
                    score,
                    f64::from_bits(s.path_s_bits.load(Relaxed)),
                )
            }
            None => ("{}".into(), "safe", -1, f64::NAN, f64::NAN),
        }
    }
}

//! The tick allocates nothing: a counting allocator watches the thread while
//! the engine ticks (coupling, guidance, re-ranking, watchdog, hand-over of
//! new grasp sets and paths) and the statistics are recorded.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use haptic_loop::controller::{Controller, ControllerConfig};
use haptic_loop::engine::Engine;
use haptic_loop::path::ReferencePath;
use haptic_loop::rerank::GraspSet;
use haptic_loop::sim::{Operator, SimDevice, SimRobot};
use haptic_loop::stats::LoopStats;
use haptic_loop::watchdog::Watchdog;
use nalgebra::{Isometry3, Vector3};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHED.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if WATCHED.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn grasps(n: usize, offset: f64) -> Arc<GraspSet> {
    let poses: Vec<Isometry3<f64>> = (0..n)
        .map(|i| {
            let f = i as f64 / n as f64;
            Isometry3::new(
                Vector3::new(
                    offset + 0.3 * f,
                    0.2 * (7.0 * f).sin(),
                    0.1 * (3.0 * f).cos(),
                ),
                Vector3::new(f, 2.0 * f, -f),
            )
        })
        .collect();
    Arc::new(GraspSet::new(&poses, &vec![0.5; n]).unwrap())
}

#[test]
fn ticks_do_not_allocate() {
    let controller = Controller::new(ControllerConfig::default()).unwrap();
    let watchdog = Watchdog::new(1_000_000, 2.0, 3).unwrap();
    let mut engine = Engine::standalone(controller, watchdog).unwrap();
    let start = Isometry3::translation(0.1, 0.0, 0.1);
    let mut device = SimDevice::new(
        start,
        Operator::Circle {
            centre: start,
            amplitude: Vector3::new(0.05, 0.05, 0.02),
            frequency: 1.0,
        },
    );
    let mut robot = SimRobot::new(start);
    let stats = LoopStats::default();
    let inputs = engine.inputs().clone();
    inputs.grasps.post(Some(grasps(5000, 0.0)));
    inputs.path.post(Some(
        ReferencePath::new(&[start, Isometry3::translation(0.3, 0.0, 0.0)]).unwrap(),
    ));
    inputs.guidance.store(true, Ordering::Relaxed);
    let mut now = 0u64;
    let mut tick = |engine: &mut Engine, device: &mut SimDevice, robot: &mut SimRobot| {
        now += 1_000_000;
        WATCHED.with(|w| w.set(true));
        engine.warm_caches();
        let report = engine.tick(now, device, robot);
        stats.wake_latency.record(1234);
        stats.compute.record(5678);
        stats.ticks.fetch_add(1, Ordering::Relaxed);
        WATCHED.with(|w| w.set(false));
        report
    };
    let mut assisted = 0;
    for i in 0..2000 {
        if i == 1000 {
            // a new set and a path cleared while running (posted outside the watched tick)
            inputs.grasps.post(Some(grasps(3000, 0.1)));
            inputs.path.post(None);
        }
        let report = tick(&mut engine, &mut device, &mut robot);
        if report.output.and_then(|o| o.best_grasp).is_some() && report.path_changed {
            assert!(i == 0 || i == 1000);
        }
        if report.mode == haptic_loop::controller::Mode::Assisted {
            assisted += 1;
        }
    }
    inputs.grasps.collect();
    assert!(assisted > 900, "guidance ran in {assisted} ticks");
    assert_eq!(engine.grasps().map(|g| g.len()), Some(3000));
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "the tick allocated or freed"
    );
}

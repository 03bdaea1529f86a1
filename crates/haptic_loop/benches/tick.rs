//! One full tick of the controller: coupling, guidance on a 200-waypoint path,
//! the hybrid split, saturation, and re-ranking among 165,000 grasps (k = 100).
//! Target: at most 20 microseconds.
//!
//! `tick` moves the hand through the heap as in the loop (about 0.3 m/s,
//! 1 ms per tick, so consecutive ticks query neighbouring grasps);
//! `tick, random hand pose every tick` jumps anywhere each time, the worst
//! case for the caches.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use haptic_loop::controller::{Controller, ControllerConfig};
use haptic_loop::device::{DeviceSample, RobotSample};
use haptic_loop::path::ReferencePath;
use haptic_loop::pose::Twist;
use haptic_loop::rerank::GraspSet;
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GRASPS: usize = 165_000;

/// Grasps on objects in a 0.6 m x 0.4 m x 0.2 m heap, any orientation.
fn grasps(rng: &mut ChaCha8Rng) -> GraspSet {
    let poses: Vec<Isometry3<f64>> = (0..GRASPS)
        .map(|_| {
            let p = Vector3::new(
                rng.gen::<f64>() * 0.6,
                rng.gen::<f64>() * 0.4,
                rng.gen::<f64>() * 0.2,
            );
            let r = Vector3::new(rng.gen(), rng.gen(), rng.gen()) * 6.0 - Vector3::repeat(3.0);
            Isometry3::new(p, r)
        })
        .collect();
    let scores: Vec<f64> = (0..GRASPS).map(|_| rng.gen()).collect();
    GraspSet::new(&poses, &scores).expect("grasp set")
}

fn path() -> ReferencePath {
    let waypoints: Vec<Isometry3<f64>> = (0..200)
        .map(|i| {
            let f = i as f64 / 199.0;
            Isometry3::new(
                Vector3::new(0.3 + 0.2 * f, 0.2 * (3.0 * f).sin(), 0.5 - 0.4 * f),
                Vector3::new(0.0, std::f64::consts::PI * f, 0.5 * f),
            )
        })
        .collect();
    ReferencePath::new(&waypoints).expect("path")
}

/// The hand at tick `i` on a slow Lissajous curve over and into the heap.
fn moving_hand(i: usize) -> Isometry3<f64> {
    let t = i as f64 * 1e-3;
    Isometry3::new(
        Vector3::new(
            0.3 + 0.25 * (0.7 * t).sin(),
            0.2 + 0.15 * (1.1 * t).sin(),
            0.2 + 0.15 * (0.5 * t).sin(),
        ),
        Vector3::new(0.3 * (0.2 * t).sin(), 2.0 + 0.5 * (0.3 * t).cos(), 0.1 * t),
    )
}

fn samples(robot: Isometry3<f64>, device: Isometry3<f64>) -> (DeviceSample, RobotSample) {
    (
        DeviceSample {
            pose: device,
            twist: Twist::new(Vector3::new(0.1, 0.0, -0.05), Vector3::zeros()),
            stamp_ns: 1,
            ..DeviceSample::default()
        },
        RobotSample {
            pose: robot,
            twist: Twist::new(Vector3::new(0.05, 0.0, -0.02), Vector3::new(0.0, 0.1, 0.0)),
            stamp_ns: 1,
            ..RobotSample::default()
        },
    )
}

fn tick(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let set = grasps(&mut rng);
    let path = path();
    let mut controller = Controller::new(ControllerConfig::default()).expect("controller");
    controller.set_guidance(true);

    let mut i = 0usize;
    c.bench_function("tick", |b| {
        b.iter(|| {
            i += 1;
            let (device, robot) = samples(moving_hand(i), moving_hand(i + 20));
            black_box(controller.step(
                black_box(&device),
                black_box(&robot),
                Some(&set),
                Some(&path),
            ))
        })
    });

    let random: Vec<Isometry3<f64>> = (0..4096)
        .map(|_| {
            let p = Vector3::new(
                rng.gen::<f64>() * 0.6,
                rng.gen::<f64>() * 0.4,
                rng.gen::<f64>() * 0.5,
            );
            Isometry3::new(p, Vector3::new(rng.gen(), rng.gen(), rng.gen()))
        })
        .collect();
    c.bench_function("tick, random hand pose every tick", |b| {
        b.iter(|| {
            i += 1;
            let pose = random[i % random.len()];
            let (device, robot) = samples(pose, pose);
            black_box(controller.step(
                black_box(&device),
                black_box(&robot),
                Some(&set),
                Some(&path),
            ))
        })
    });
}

criterion_group!(benches, tick);
criterion_main!(benches);

//! Distances to a surface known by random samples: points of the surface in
//! the gaps between samples are on it, points off it are as far as they are
//! off its plane.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spectral_core::kdtree::nearest_distances;
use spectral_core::surface_distance::{surface_distances, SampledSurface};

/// `count` points at random on the square |x|, |y| < 0.05 of the plane z = 0.
fn random_square(count: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| [rng.gen_range(-0.05..0.05), rng.gen_range(-0.05..0.05), 0.0])
        .collect()
}

#[test]
fn points_in_the_gaps_are_on_the_surface_and_heights_are_kept() {
    // About 2.5 mm between samples, as a model sampled for grasping.
    let samples = random_square(1600, 1);
    let up = vec![[0.0, 0.0, 1.0]; samples.len()];
    // A scan of the middle of the square, 1 mm apart.
    let scan: Vec<[f64; 3]> = (0..60)
        .flat_map(|i| {
            (0..60).map(move |j| [-0.03 + 0.001 * i as f64, -0.03 + 0.001 * j as f64, 0.0])
        })
        .collect();
    let to_samples = nearest_distances(&scan, &samples).unwrap();
    let to_surface = surface_distances(&scan, &samples, &up, None).unwrap();
    // Many scanned points lie more than 2 mm from every sample...
    let far = to_samples.iter().filter(|&&d| d > 0.002).count();
    assert!(far > scan.len() / 20, "{far}");
    // ...but nearly all lie on the sampled surface, and none far from it.
    let on = to_surface.iter().filter(|&&d| d < 1e-9).count();
    assert!(
        on as f64 > 0.98 * scan.len() as f64,
        "{on} of {}",
        scan.len()
    );
    let worst = to_surface.iter().copied().fold(0.0, f64::max);
    assert!(worst < 0.0015, "{worst}");
    // Above or below the surface the height is the distance.
    for h in [0.002, -0.004, 0.01] {
        let lifted: Vec<[f64; 3]> = scan.iter().map(|p| [p[0], p[1], h]).collect();
        let d = surface_distances(&lifted, &samples, &up, None).unwrap();
        for (d, on_plane) in d.iter().zip(&to_surface) {
            assert!(*d >= h.abs() - 1e-12, "{d} at height {h}");
            if *on_plane < 1e-9 {
                assert!((d - h.abs()).abs() < 1e-9, "{d} at height {h}");
            }
        }
    }
    // Past the edge of the square the distance grows again.
    let beyond = surface_distances(&[[0.09, 0.0, 0.0]], &samples, &up, None).unwrap()[0];
    assert!(beyond > 0.02, "{beyond}");
}

#[test]
fn the_disc_radius_follows_the_sample_spacing_or_is_given() {
    let up = vec![[0.0, 0.0, 2.0]; 1600];
    let dense = SampledSurface::new(&random_square(1600, 2), &up, None).unwrap();
    let sparse = SampledSurface::new(&random_square(400, 2), &up[..400], None).unwrap();
    // Four times fewer samples: twice the spacing.
    let ratio = sparse.radius() / dense.radius();
    assert!((1.6..2.4).contains(&ratio), "{ratio}");
    let given = SampledSurface::new(&random_square(400, 2), &up[..400], Some(0.0)).unwrap();
    assert_eq!(given.radius(), 0.0);
    // Normals of any length: the distance off the plane is in metres.
    let (d, _) = dense.distance([0.0, 0.0, 0.003]);
    assert!((d - 0.003).abs() < 1e-12, "{d}");
}

#[test]
fn bad_surfaces_are_refused() {
    let points = random_square(10, 3);
    let up = vec![[0.0, 0.0, 1.0]; 10];
    assert!(SampledSurface::new(&[], &[], None).is_err());
    assert!(SampledSurface::new(&points, &up[..9], None).is_err());
    let mut zero = up.clone();
    zero[4] = [0.0; 3];
    assert!(SampledSurface::new(&points, &zero, None).is_err());
    assert!(SampledSurface::new(&points, &up, Some(-1.0)).is_err());
    assert!(SampledSurface::new(&points, &up, Some(f64::NAN)).is_err());
    assert!(surface_distances(&[[f64::NAN, 0.0, 0.0]], &points, &up, None).is_err());
}

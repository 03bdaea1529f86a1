//! spectral_core: the Fourier machinery of spectele.
//!
//! - [`s2_grid`]: the Driscoll-Healy / SOFT sampling grid of the sphere and its quadrature.
//! - [`egi`]: Extended Gaussian Images and Binary EGIs with their point-set maps.
//! - [`wigner`]: Wigner small-d functions, tabulated per bandwidth and cached.
//! - [`sht`]: the spherical harmonic transform on the grid, forward and inverse.
//! - [`euler`]: ZYZ Euler angles and the SOFT grid of SO(3).
//! - [`so3_correlation`]: the fast correlation of two functions on S^2 over all of SO(3).
//! - [`so3_peaks`]: local maxima of a correlation on the SO(3) grid, refined below the grid.
//! - [`voxel`], [`fft3`], [`phase_correlation`]: the translation search on R^3.
//! - [`pose_search`]: that search for many rotation candidates at once (the pose estimator).
//! - [`pose_regions`]: rotation and translation candidates from scene regions the size of the model.
//! - [`kdtree`]: a static kd-tree for k-nearest and radius queries on points of R^3.
//! - [`normals`]: PCA surface normals oriented towards the viewpoints.
//! - [`downsample`]: voxel-grid downsampling of point clouds.
//! - [`icp`]: point-to-plane ICP against a scene indexed once ([`icp::SceneIndex`]).
//! - [`rigid`]: rigid transforms as 4x4 matrices and the 3-vector arithmetic of the pose code.
//! - [`pose_score`]: the visible-surface fitness of a pose against the scene.
//! - [`pose_overhang`]: reverse evidence, scene surface going on past a posed model's edge.
//! - [`visibility`]: per-camera depth maps, and which points of a posed model the cameras could see.
//! - [`surface_distance`]: distance from points to a surface known by samples with normals.
//! - [`unobserved`]: the space no camera saw through, sampled as obstacle points.
//! - [`grasp`]: SpectGRASP parallel-jaw grasp planning ranked by LoCoMo.
//!
//! Pure Rust; the Python layer lives in the `spectele_py` crate.

pub mod downsample;
pub mod egi;
pub mod error;
pub mod euler;
pub mod fft3;
pub mod grasp;
pub mod icp;
pub mod icp_seen;
pub mod kdtree;
pub mod memory;
pub mod normals;
pub mod phase_correlation;
pub mod pose_overhang;
pub mod pose_regions;
pub mod pose_score;
pub mod pose_search;
pub mod rigid;
pub mod s2_grid;
pub mod sht;
pub mod so3_correlation;
pub mod so3_peaks;
pub mod surface_distance;
pub mod table_rest;
#[cfg(test)]
pub(crate) mod test_shapes;
pub mod unobserved;
pub mod visibility;
pub mod voxel;
pub mod wigner;

pub use error::{Result, SpectralError};

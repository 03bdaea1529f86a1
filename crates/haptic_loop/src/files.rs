//! Grasp-set and reference-path files, as the binary reads them (and
//! re-reads when they change). JSON, so that any process can write them:
//!
//! - grasps: `{"poses": [T_world_tcp, ...], "scores": [r_i, ...]}`
//! - path: `{"poses": [T_world_tcp, ...]}` (the waypoints, in order)
//!
//! Each pose is a 4x4 row-major nested list (`numpy.ndarray.tolist()` of a
//! `(4, 4)` array) or a flat list of 16 numbers.

use std::path::Path;

use nalgebra::Isometry3;
use serde::Deserialize;

use crate::error::{HapticError, Result};
use crate::path::ReferencePath;
use crate::pose::isometries_from_flat;
use crate::rerank::GraspSet;

#[derive(Deserialize)]
#[serde(untagged)]
enum PoseJson {
    Nested([[f64; 4]; 4]),
    Flat([f64; 16]),
}

#[derive(Deserialize)]
struct GraspsJson {
    poses: Vec<PoseJson>,
    scores: Vec<f64>,
}

#[derive(Deserialize)]
struct PathJson {
    poses: Vec<PoseJson>,
}

fn poses(list: &[PoseJson], what: &'static str) -> Result<Vec<Isometry3<f64>>> {
    let mut flat = Vec::with_capacity(16 * list.len());
    for p in list {
        match p {
            PoseJson::Nested(m) => flat.extend(m.iter().flatten()),
            PoseJson::Flat(f) => flat.extend(f),
        }
    }
    isometries_from_flat(&flat, what)
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path)
        .map_err(|e| HapticError::io(format!("reading {}", path.display()), &e))
}

fn parse_error(path: &Path, e: serde_json::Error, expected: &str) -> HapticError {
    HapticError::Config(format!("{} is not a {expected} file: {e}", path.display()))
}

/// Reads a grasp-set file.
pub fn read_grasps(path: &Path) -> Result<GraspSet> {
    let parsed: GraspsJson = serde_json::from_str(&read(path)?)
        .map_err(|e| parse_error(path, e, r#"grasp-set ({"poses": [...], "scores": [...]})"#))?;
    GraspSet::new(&poses(&parsed.poses, "grasp pose")?, &parsed.scores)
}

/// Reads a reference-path file.
pub fn read_path(path: &Path) -> Result<ReferencePath> {
    let parsed: PathJson = serde_json::from_str(&read(path)?)
        .map_err(|e| parse_error(path, e, r#"reference-path ({"poses": [...]})"#))?;
    ReferencePath::new(&poses(&parsed.poses, "path waypoint")?)
}

/// Watches a file's modification time and size.
#[derive(Debug, Clone, PartialEq)]
pub struct FileWatch {
    path: std::path::PathBuf,
    seen: Option<(std::time::SystemTime, u64)>,
}

impl FileWatch {
    pub fn new(path: impl Into<std::path::PathBuf>) -> Self {
        Self {
            path: path.into(),
            seen: None,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True the first time the file is seen and whenever it changed since.
    pub fn changed(&mut self) -> bool {
        let now = std::fs::metadata(&self.path)
            .ok()
            .and_then(|m| Some((m.modified().ok()?, m.len())));
        if now.is_some() && now != self.seen {
            self.seen = now;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_nested_and_flat_poses_and_names_bad_files() {
        let dir = std::env::temp_dir().join(format!("spectele-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let g = dir.join("grasps.json");
        std::fs::write(
            &g,
            r#"{"poses": [[[1,0,0,0.1],[0,1,0,0],[0,0,1,0],[0,0,0,1]],
                          [1,0,0,0.2, 0,1,0,0, 0,0,1,0, 0,0,0,1]], "scores": [0.5, 0.9]}"#,
        )
        .unwrap();
        let set = read_grasps(&g).unwrap();
        assert_eq!(set.len(), 2);
        let mut w = FileWatch::new(&g);
        assert!(w.changed());
        assert!(!w.changed());
        std::fs::write(&g, r#"{"poses": [], "scores": []}"#).unwrap();
        assert!(w.changed());
        assert!(read_grasps(&g).is_err(), "an empty set is refused");
        let p = dir.join("path.json");
        std::fs::write(&p, r#"{"poses": "nope"}"#).unwrap();
        let e = read_path(&p).unwrap_err().to_string();
        assert!(e.contains("reference-path"), "{e}");
        assert!(read_path(&dir.join("missing.json")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

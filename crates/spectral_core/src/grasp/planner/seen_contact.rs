//! Grasps that touch the object where the scan saw it rank first.
//!
//! The object region is often the object's model at an estimated pose, which
//! fills in what the cameras did not see. Where the pose is wrong about an
//! unseen part (a pitcher turned about its axis, its handle where the scan
//! shows nothing), grasps on that part close on air, and the pose's score
//! cannot tell: the part was not seen. A grasp with a contact on scanned
//! surface rests on what was seen. In the grasp-success bench (heaps 16-31)
//! the top grasps of two pitchers were such phantom handles, on poses whose
//! ADD-S was 5 mm but turned 137 degrees about the axis.

use crate::error::Result;
use crate::grasp::grasp_set::Grasp;
use crate::grasp::vec3::Vec3;
use crate::kdtree::KdTree;

/// Moves the grasps with a contact within `reach` of a `scene` point before
/// the others, each part keeping its order (best first); returns how many
/// have one. Nothing moves when the scene is empty.
pub(super) fn seen_first(grasps: &mut Vec<Grasp>, scene: &[Vec3], reach: f64) -> Result<usize> {
    if scene.is_empty() || grasps.is_empty() {
        return Ok(0);
    }
    let tree = KdTree::build(scene)?;
    let seen: Vec<bool> = grasps
        .iter()
        .map(|g| {
            g.contacts
                .iter()
                .any(|&c| tree.nearest_within(c, reach).is_some())
        })
        .collect();
    let count = seen.iter().filter(|&&s| s).count();
    let mut ranked: Vec<(bool, Grasp)> = seen.into_iter().zip(grasps.drain(..)).collect();
    // A stable sort: within each part the score order stays.
    ranked.sort_by_key(|(s, _)| !*s);
    grasps.extend(ranked.into_iter().map(|(_, g)| g));
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grasp(score: f64, contact: Vec3) -> Grasp {
        Grasp {
            axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            tcp: contact,
            width: 0.02,
            score,
            contacts: [contact, [contact[0], contact[1] + 0.02, contact[2]]],
            normals: [[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]],
        }
    }

    #[test]
    fn grasps_touching_the_scan_come_first_in_score_order() {
        let scene = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        let mut grasps = vec![
            grasp(0.9, [0.5, 0.5, 0.5]),
            grasp(0.8, [0.1, 0.001, 0.0]),
            grasp(0.7, [0.3, 0.3, 0.3]),
            grasp(0.6, [0.0, 0.0, 0.002]),
        ];
        let count = seen_first(&mut grasps, &scene, 0.004).unwrap();
        assert_eq!(count, 2);
        let scores: Vec<f64> = grasps.iter().map(|g| g.score).collect();
        assert_eq!(scores, [0.8, 0.6, 0.9, 0.7]);
        // The second contact counts as well.
        let mut far = vec![grasp(0.5, [0.0, -0.02, 0.0]), grasp(0.4, [0.5, 0.5, 0.5])];
        assert_eq!(seen_first(&mut far, &scene, 0.004).unwrap(), 1);
        // An empty scan moves nothing.
        assert_eq!(seen_first(&mut grasps, &[], 0.004).unwrap(), 0);
        assert_eq!(grasps[0].score, 0.8);
    }
}

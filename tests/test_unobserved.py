"""The unobserved space around a target and grasp planning that keeps out of it.

The scene: a camera level with the table looks along +x at a tall box (the
target); a second box stands behind it, hidden from the camera. The scan holds
only the target's front face.
"""

from __future__ import annotations

import numpy as np
import pytest
import spectele as st
from spectele import _core
from spectele.errors import NonFiniteError, OutOfRangeError, ShapeError
from spectele.grasp import check_grasp, unobserved_space

HALF = np.array([0.02, 0.02, 0.05])
HIDDEN_BOX = np.array([0.10, 0.0, 0.05])


def box_surface(half: np.ndarray, centre: np.ndarray, step: float) -> st.PointCloud:
    """Points every ``step`` on the faces of a box, outward normals."""
    points, normals = [], []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        grid = np.stack(
            np.meshgrid(
                np.arange(-half[u], half[u] + 1e-9, step),
                np.arange(-half[v], half[v] + 1e-9, step),
            ),
            axis=-1,
        ).reshape(-1, 2)
        for sign in (-1.0, 1.0):
            p = np.zeros((len(grid), 3))
            p[:, axis] = sign * half[axis]
            p[:, [u, v]] = grid
            n = np.zeros_like(p)
            n[:, axis] = sign
            points.append(p + centre)
            normals.append(n)
    return st.PointCloud(np.vstack(points), np.vstack(normals))


def seen_parts(*parts: tuple[st.PointCloud, np.ndarray]) -> st.PointCloud:
    """The scan of several clouds, each cut to the points its mask says were seen."""
    return st.PointCloud(
        np.vstack([cloud.points[seen] for cloud, seen in parts]),
        np.vstack([cloud.normals[seen] for cloud, seen in parts]),
    )


def camera_looking_along_x() -> np.ndarray:
    """``T_world_camera`` of an optical frame (z forward, y down) at x = -0.5."""
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]
    T[:3, 3] = [-0.5, 0.0, 0.05]
    return T


@pytest.fixture(scope="module")
def scene() -> tuple[st.PointCloud, st.PointCloud, np.ndarray, np.ndarray]:
    """(target model, scan, camera poses, unobserved points)."""
    target = box_surface(HALF, HALF * [0, 0, 1], 0.003)
    front = target.points[:, 0] < -HALF[0] + 1e-9
    scan = st.PointCloud(target.points[front], target.normals[front])
    views = camera_looking_along_x()[None]
    # The box behind is seen nowhere, not even in part: only the strict rule
    # (the target's shadow beyond its reach is an obstacle) keeps its place.
    hidden = unobserved_space(
        scan, views, target, table_height=0.0, stereo_baseline=0.0, neighbour_clearance=None
    )
    return target, scan, views, hidden


def near(points: np.ndarray, q: np.ndarray, within: float) -> bool:
    return bool(len(points)) and float(np.linalg.norm(points - q, axis=1).min()) < within


def test_space_hidden_behind_the_target_far_from_it_is_unobserved(
    scene: tuple[st.PointCloud, st.PointCloud, np.ndarray, np.ndarray],
) -> None:
    target, _, _, hidden = scene
    assert hidden.shape[1] == 3 and len(hidden) > 0
    # The hidden box's place, 8 cm behind the target, is not known to be free.
    assert near(hidden, HIDDEN_BOX, 0.005)
    # In front of the target the camera saw through; beside it, out of view or
    # seen past its edges: free.
    assert not near(hidden, np.array([-0.06, 0.0, 0.05]), 0.01)
    # Nothing inside the target or right at its hidden back (its own side).
    inside = np.all(np.abs(hidden - HALF * [0, 0, 1]) < HALF + 0.005, axis=1)
    assert not inside.any()
    assert not near(hidden, np.array([HALF[0] + 0.01, 0.0, 0.05]), 0.004)
    # All of it lies in the target's shadow, behind it.
    assert (hidden[:, 0] > HALF[0]).all()


def test_a_grasp_through_the_unseen_space_is_rejected_only_with_the_option(
    scene: tuple[st.PointCloud, st.PointCloud, np.ndarray, np.ndarray],
) -> None:
    target, scan, _, hidden = scene
    free = st.plan_grasps(target, scene=scan, table_height=0.0, rotations_about_axis=12)
    careful = st.plan_grasps(
        target, scene=scan, table_height=0.0, rotations_about_axis=12, occluded=hidden
    )
    assert len(careful) > 0
    through = [
        i
        for i in range(len(free))
        if any(check_grasp(scan, free.poses[i], free.widths[i], occluded=hidden).values())
    ]
    assert through, "some grasp without the option comes in through the hidden box"
    # Among them those that come in from behind (approach along -x).
    assert any(free.poses[i][0, 2] < -0.9 for i in through)
    assert len(careful) < len(free)
    for T, w in zip(careful.poses, careful.widths, strict=True):
        report = check_grasp(scan, T, w, table_height=0.0, occluded=hidden)
        assert not any(report.values()), report


def test_the_space_beneath_a_target_held_up_off_the_table_stays_unobserved() -> None:
    # A box seen from straight above, its bottom 5 cm over the table: what
    # holds it up is beneath it, where no camera looked.
    half, centre = np.array([0.03, 0.03, 0.02]), np.array([0.0, 0.0, 0.07])
    target = box_surface(half, centre, 0.003)
    top = target.points[:, 2] > centre[2] + half[2] - 1e-9
    scan = st.PointCloud(target.points[top], target.normals[top])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]
    T[:3, 3] = [0.0, 0.0, 0.5]
    views = T[None]

    def beneath(hidden: np.ndarray) -> int:
        under = (np.abs(hidden[:, :2]) < 0.02).all(axis=1) & (hidden[:, 2] < 0.04)
        return int(under.sum())

    kept = unobserved_space(scan, views, target, table_height=0.0, stereo_baseline=0.0)
    trusted = unobserved_space(
        scan, views, target, table_height=0.0, stereo_baseline=0.0, support_gap=None
    )
    assert beneath(kept) > 50
    # Without the rule the target's own shadow within reach is free, there too.
    assert beneath(trusted) == 0
    # A gap larger than the target's height over the table: it rests on the table.
    resting = unobserved_space(
        scan, views, target, table_height=0.0, stereo_baseline=0.0, support_gap=0.06
    )
    assert beneath(resting) == 0
    with pytest.raises(OutOfRangeError, match="support_gap"):
        unobserved_space(scan, views, target, table_height=0.0, support_gap=-0.001)


def test_bad_input_names_what_was_wrong(
    scene: tuple[st.PointCloud, st.PointCloud, np.ndarray, np.ndarray],
) -> None:
    target, scan, views, _ = scene
    with pytest.raises(ShapeError, match=r"\(V, 4, 4\)"):
        unobserved_space(scan, np.zeros((2, 3)), target)
    with pytest.raises(ShapeError, match="PointCloud"):
        unobserved_space(scan.points, views, target)  # type: ignore[arg-type]
    with pytest.raises(OutOfRangeError, match="spacing must be a finite length > 0"):
        unobserved_space(scan, views, target, spacing=0.0)
    with pytest.raises(OutOfRangeError, match="target_shadow"):
        unobserved_space(scan, views, target, target_shadow=-1.0)
    with pytest.raises(OutOfRangeError, match="at most 200000000 points"):
        unobserved_space(scan, views, target, spacing=1e-4)
    with pytest.raises(ShapeError, match=r"occluded must be points of shape \(M, 3\)"):
        st.plan_grasps(target, scene=scan, occluded=np.zeros((4, 2)))
    with pytest.raises(NonFiniteError, match="occluded"):
        st.plan_grasps(target, scene=scan, occluded=np.full((1, 3), np.nan))


def test_a_sparsely_sampled_target_casts_no_shadow_with_its_own_scan() -> None:
    # The target's model sampled at random about 5 mm apart, its front face
    # scanned every 1 mm: most scanned points lie in gaps between samples,
    # farther from every sample than the margin, yet on the model's surface.
    rng = np.random.default_rng(3)
    dense = box_surface(HALF, HALF * [0, 0, 1], 0.001)
    pick = rng.choice(len(dense), size=len(dense) // 25, replace=False)
    model = st.PointCloud(dense.points[pick], dense.normals[pick])
    front = dense.points[:, 0] < -HALF[0] + 1e-9
    scan = st.PointCloud(dense.points[front], dense.normals[front])
    far = _core.nearest_distances(scan.points, model.points) > 0.003
    assert far.mean() > 0.1
    views = camera_looking_along_x()[None]
    hidden = unobserved_space(
        scan, views, model, table_height=0.0, stereo_baseline=0.0, neighbour_clearance=None
    )
    # Just behind the target, within its shadow reach: its own shadow, free.
    behind = (hidden[:, 0] > HALF[0] + 0.005) & (hidden[:, 0] < HALF[0] + 0.02)
    assert not behind.any(), hidden[behind][:5]
    # Beyond the reach the shadow is still an obstacle.
    assert near(hidden, HIDDEN_BOX, 0.005)


def test_the_targets_far_shadow_is_free_only_near_no_seen_neighbour() -> None:
    target = box_surface(HALF, HALF * [0, 0, 1], 0.003)
    # A neighbour beside and behind the target, its front face in view.
    neighbour = box_surface(np.array([0.02, 0.02, 0.03]), np.array([0.10, 0.07, 0.03]), 0.003)
    seen_n = neighbour.points[:, 0] < 0.08 + 1e-9
    scan = seen_parts((target, target.points[:, 0] < -HALF[0] + 1e-9), (neighbour, seen_n))
    views = camera_looking_along_x()[None]
    clearance = 0.05

    def hidden_with(neighbour_clearance: float | None) -> np.ndarray:
        return unobserved_space(
            scan,
            views,
            target,
            table_height=0.0,
            stereo_baseline=0.0,
            neighbour_clearance=neighbour_clearance,
        )

    strict, hidden = hidden_with(None), hidden_with(clearance)
    # Only points are dropped.
    assert {tuple(p) for p in np.round(hidden, 6)} <= {tuple(p) for p in np.round(strict, 6)}
    # In the target's shadow far from the neighbour (6 cm behind the target): free.
    far = np.array([0.08, -0.01, 0.08])
    assert near(strict, far, 0.004) and not near(hidden, far, 0.004)
    # In the target's shadow near the neighbour, and behind the neighbour: not.
    assert near(hidden, np.array([0.06, 0.015, 0.03]), 0.004)
    assert near(hidden, np.array([0.14, 0.07, 0.03]), 0.004)
    # Whatever is left is near the neighbour's scan or in its shadow (behind its face).
    d = np.linalg.norm(hidden[:, None] - neighbour.points[seen_n][None], axis=2).min(axis=1)
    assert ((d <= clearance + 1e-9) | (hidden[:, 0] > 0.08)).all()


def test_the_crevice_before_a_neighbours_seen_face_is_free_near_the_target() -> None:
    target = box_surface(HALF, HALF * [0, 0, 1], 0.003)
    # A taller neighbour 3 cm behind the target: the camera sees its front
    # face above the target, and nothing of the crevice between the two.
    neighbour = box_surface(np.array([0.02, 0.04, 0.1]), np.array([0.07, 0.0, 0.1]), 0.003)
    seen_n = (neighbour.points[:, 0] < 0.05 + 1e-9) & (neighbour.points[:, 2] > 0.105)
    scan = seen_parts((target, target.points[:, 0] < -HALF[0] + 1e-9), (neighbour, seen_n))
    views = camera_looking_along_x()[None]

    def hidden_with(front_reach: float | None) -> np.ndarray:
        # The target's shadow rules off: only the front rule frees the crevice.
        return unobserved_space(
            scan,
            views,
            target,
            table_height=0.0,
            stereo_baseline=0.0,
            target_shadow=0.0,
            neighbour_clearance=None,
            front_reach=front_reach,
        )

    def crevice(hidden: np.ndarray, lo: float, hi: float) -> int:
        inside = (hidden[:, 0] > 0.024) & (hidden[:, 0] < 0.036) & (np.abs(hidden[:, 1]) < 0.015)
        return int((inside & (hidden[:, 2] >= lo) & (hidden[:, 2] < hi)).sum())

    def behind_face(hidden: np.ndarray) -> int:
        return int(((hidden[:, 0] > 0.055) & (hidden[:, 2] < 0.09)).sum())

    off, on = hidden_with(None), hidden_with(0.03)
    # The crevice just below the seen part of the face is free; far below
    # it, beside the face's unseen part, it stays hidden.
    assert crevice(off, 0.083, 0.1) > 5
    assert crevice(on, 0.083, 0.1) == 0
    assert crevice(on, 0.0, 0.04) == crevice(off, 0.0, 0.04) > 20
    # Behind the neighbour's seen face (its inside, its hidden back) stays hidden.
    assert behind_face(on) == behind_face(off) > 20
    with pytest.raises(OutOfRangeError, match="front_reach"):
        unobserved_space(scan, views, target, front_reach=-0.01)


def camera_at(origin: list[float], target: list[float]) -> np.ndarray:
    """``T_world_camera`` of an optical frame at ``origin`` looking at ``target``."""
    forward = np.subtract(target, origin) / np.linalg.norm(np.subtract(target, origin))
    right = np.cross(forward, [0.0, 1.0, 0.0] if abs(forward[1]) < 0.9 else [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, np.cross(forward, right), forward, origin
    return T


def test_a_hole_the_sensor_left_is_unobserved_where_another_view_has_it_behind_a_surface() -> None:
    # A box top 5 cm up with a 2 cm patch the sensor did not measure (seen at
    # a grazing angle, say), the table the scan cropped around it, less what
    # the patch hid from the camera above.
    step = 0.002
    grid = np.stack(np.meshgrid(*[np.arange(-0.05, 0.05 + 1e-9, step)] * 2), -1).reshape(-1, 2)
    patch = np.all((grid >= 0.0) & (grid <= 0.02), axis=1)
    top = np.column_stack([grid[~patch], np.full((~patch).sum(), 0.05)])
    scan = st.PointCloud(top, np.tile([0.0, 0.0, 1.0], (len(top), 1)))
    floor = np.stack(np.meshgrid(*[np.arange(-0.3, 0.3 + 1e-9, step)] * 2), -1).reshape(-1, 2)
    shadow = np.all((floor >= -0.002) & (floor <= 0.024), axis=1)
    backdrop = np.column_stack([floor[~shadow], np.zeros((~shadow).sum())])
    above = camera_at([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    views = np.stack([above, camera_at([0.3, 0.0, 0.3], [0.0, 0.0, 0.03])])
    fov = (90.0, 90.0)
    plain = unobserved_space(
        scan, views, table_height=0.0, stereo_baseline=0.0, field_of_view_deg=fov
    )
    backed = unobserved_space(
        scan, views, table_height=0.0, stereo_baseline=0.0, field_of_view_deg=fov, backdrop=backdrop
    )

    def near(points: np.ndarray, centre: list[float]) -> int:
        """How many of ``points`` lie within a sample spacing of ``centre`` (2 cm tall)."""
        return int(np.all(np.abs(points - centre) <= [0.005, 0.005, 0.01], axis=1).sum())

    # Under the patch: seen through its hole from above, behind the top from the side.
    assert near(plain, [0.01, 0.01, 0.03]) == 0
    assert near(backed, [0.01, 0.01, 0.03]) > 0
    # Under the measured top it is unobserved either way; over the table beside it, neither.
    assert near(plain, [-0.025, -0.025, 0.03]) > 0
    assert near(backed, [-0.025, -0.025, 0.03]) > 0
    assert near(backed, [0.1, 0.0, 0.02]) == 0
    with pytest.raises(ShapeError, match="backdrop"):
        unobserved_space(scan, views, table_height=0.0, backdrop=backdrop[:, :2])

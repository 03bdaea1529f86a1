"""Grasp re-ranking by the dual-quaternion error to the hand (eqs. dq_error
and re_ranking of the paper) among the k grasps closest in position."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._validate import real_array
from ..errors import ShapeError
from ._config import pose_matrix, pose_stack


@dataclass(frozen=True)
class RankedGrasps:
    """Re-ranked grasps, best first: indices into the set, updated scores
    ``r_i'`` and the distances ``d_r`` of eq. re_ranking."""

    indices: NDArray[np.int64]
    scores: NDArray[np.float64]
    distances: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.indices)

    @property
    def best(self) -> int:
        """Index of the best grasp."""
        return int(self.indices[0])


def _poses_and_scores(grasps: Any, scores: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    poses_like = getattr(grasps, "poses", grasps)
    poses = pose_stack(poses_like, "grasp poses")
    if scores is None:
        scores = getattr(grasps, "scores", None)
    if scores is None:
        scores = np.ones(len(poses))
    score_array = real_array(scores, "grasp scores", 1, "(N,)")
    if len(score_array) != len(poses):
        raise ShapeError(
            f"grasp scores must have one entry per pose ({len(poses)}), got {len(score_array)}"
        )
    return poses, score_array


class GraspIndex:
    """A grasp set indexed by position, for many re-rankings (the index is
    built once; building it for 165,000 grasps takes tens of milliseconds).

    ``grasps`` is an object with ``.poses`` (N, 4, 4) ``T_world_tcp`` and
    ``.scores`` (N,) (a GraspSet), or an (N, 4, 4) array; ``scores`` overrides
    the set's scores (all 1 when neither is given).
    """

    def __init__(self, grasps: Any, scores: Any = None) -> None:
        poses, score_array = _poses_and_scores(grasps, scores)
        self._native = _core.GraspIndex(poses, score_array)

    def __len__(self) -> int:
        return len(self._native)

    def rerank(self, T_world_hand: Any, k: int = 100) -> RankedGrasps:
        """The ``k`` grasps nearest to the hand, re-ranked (eq. re_ranking), best first."""
        hand = pose_matrix(T_world_hand, "T_world_hand")
        indices, scores, distances = self._native.rerank(hand, int(k))
        return RankedGrasps(indices, scores, distances)


def rerank(grasps: Any, T_world_hand: Any, k: int = 100, scores: Any = None) -> RankedGrasps:
    """Re-ranks ``grasps`` for the hand pose ``T_world_hand`` (eqs. dq_error
    and re_ranking): among the ``k`` grasps closest in position, the score of
    grasp i becomes ``r_i' = (max d_r - d_r) / (max d_r - min d_r) r_i`` with
    ``d_r = (lambda_t t . l)^2 + (lambda_r theta)^2``, ``lambda_r = 1/pi`` and
    ``lambda_t`` the inverse of the largest translation among the k.

    ``grasps``: a GraspSet (``.poses``, ``.scores``) or an (N, 4, 4) array of
    ``T_world_tcp`` (then ``scores``, default all 1). For repeated queries on
    one set, build a :class:`GraspIndex` once.
    """
    return GraspIndex(grasps, scores).rerank(T_world_hand, k)

"""The fetch plan: ranked (body pose, grasp) pairs from the joint optimisation, and which failed."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Choice:
    """The body pose and grasp being tried, and their joint score."""

    body_index: int
    grasp_index: int
    body_pose: np.ndarray
    grasp_pose: np.ndarray
    grasp_width: float
    score: float


@dataclass
class FetchPlan:
    """Joint scores (bodies x grasps) with the pairs and body poses already given up on."""

    scores: np.ndarray  # (B, K), -inf where a pair is infeasible
    body_poses: np.ndarray  # (B, 4, 4)
    grasp_poses: np.ndarray  # (K, 4, 4)
    grasp_widths: np.ndarray  # (K,)
    failed_pairs: set[tuple[int, int]] = field(default_factory=set)
    failed_bodies: set[int] = field(default_factory=set)

    def next_choice(self) -> Choice | None:
        """The best pair not yet given up on, or None when every feasible pair has failed."""
        scores = self.scores.copy()
        for body in self.failed_bodies:
            scores[body, :] = -np.inf
        for body, grasp in self.failed_pairs:
            scores[body, grasp] = -np.inf
        if scores.size == 0 or not np.isfinite(scores).any():
            return None
        body, grasp = np.unravel_index(int(np.argmax(scores)), scores.shape)
        return Choice(int(body), int(grasp), self.body_poses[body], self.grasp_poses[grasp],
                      float(self.grasp_widths[grasp]), float(scores[body, grasp]))

    def remaining(self) -> int:
        """How many feasible pairs are left."""
        mask = np.isfinite(self.scores)
        for body in self.failed_bodies:
            mask[body, :] = False
        for body, grasp in self.failed_pairs:
            mask[body, grasp] = False
        return int(mask.sum())

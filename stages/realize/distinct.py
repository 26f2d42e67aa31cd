"""Distinct grasps: runs that end in the same grasp (palm pose and joints within a small
tolerance) count once (pure numpy).

Two grasps are the same when their palm origins are within ``pos_tol`` m, their palm rotations
within ``rot_tol`` rad of each other, and every joint within ``joint_tol`` rad. Grasps are
grouped greedily in order: each joins the first earlier representative it matches, else starts
a group of its own (the relation is not transitive, so the order fixes the grouping; with
tolerances far below the spread between different grasps it does not matter).
"""

from __future__ import annotations

import numpy as np

#: defaults: 1 mm, 1 degree, 1 degree
POS_TOL = 1e-3
ROT_TOL = float(np.deg2rad(1.0))
JOINT_TOL = float(np.deg2rad(1.0))


def same_matrix(palm2obj: np.ndarray, joints: np.ndarray, *, pos_tol: float = POS_TOL,
                rot_tol: float = ROT_TOL, joint_tol: float = JOINT_TOL) -> np.ndarray:
    """(n, n) bool: grasp i equals grasp j. ``palm2obj (n,4,4)``, ``joints (n,J)`` rad."""
    t = np.asarray(palm2obj, float)
    q = np.asarray(joints, float)
    d_pos = np.linalg.norm(t[:, None, :3, 3] - t[None, :, :3, 3], axis=-1)
    # trace(Ri^T Rj) = sum of the elementwise product
    tr = np.einsum("iab,jab->ij", t[:, :3, :3], t[:, :3, :3])
    ang = np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))
    d_q = np.abs(q[:, None, :] - q[None, :, :]).max(-1) if q.shape[1] else np.zeros(d_pos.shape)
    return (d_pos <= pos_tol) & (ang <= rot_tol) & (d_q <= joint_tol)


def group_labels(palm2obj: np.ndarray, joints: np.ndarray, **tol: float) -> np.ndarray:
    """(n,) int64: the index of each grasp's group representative (first member)."""
    same = same_matrix(palm2obj, joints, **tol)
    n = len(same)
    labels = np.full(n, -1, np.int64)
    reps: list[int] = []
    for i in range(n):
        hit = next((r for r in reps if same[i, r]), None)
        if hit is None:
            reps.append(i)
            hit = i
        labels[i] = hit
    return labels


def count_distinct(palm2obj: np.ndarray, joints: np.ndarray, **tol: float) -> int:
    """Number of distinct grasps among ``palm2obj (n,4,4)``, ``joints (n,J)``."""
    if len(palm2obj) == 0:
        return 0
    return int(len(np.unique(group_labels(palm2obj, joints, **tol))))


def count_distinct_reference(palm2obj, joints, pos_tol: float = POS_TOL, rot_tol: float = ROT_TOL,
                             joint_tol: float = JOINT_TOL) -> int:
    """Scalar reference of :func:`count_distinct` (one pair at a time), for the tests."""
    reps: list[int] = []
    for i in range(len(palm2obj)):
        for r in reps:
            a, b = np.asarray(palm2obj[i]), np.asarray(palm2obj[r])
            c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2
            if (np.linalg.norm(a[:3, 3] - b[:3, 3]) <= pos_tol
                    and np.arccos(min(1.0, max(-1.0, c))) <= rot_tol
                    and max(abs(x - y) for x, y in zip(joints[i], joints[r], strict=True)) <= joint_tol):
                break
        else:
            reps.append(i)
    return len(reps)

"""Distinct grasps: identical runs count once; the vectorised count matches the reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fgs.geometry.transforms import make_transform, random_rotation, rot_axis_angle
from fgs.realize.distinct import count_distinct, count_distinct_reference, group_labels


def _grasps(rng, n):
    rots = random_rotation(rng, n)
    return (np.array([make_transform(r, rng.uniform(-0.1, 0.1, 3)) for r in rots]),
            rng.uniform(0, 2, (n, 8)))


def test_copies_within_tolerance_count_once():
    rng = np.random.default_rng(0)
    palms, joints = _grasps(rng, 4)
    # run 4 = run 1 moved 0.5 mm and turned 0.5 deg; run 5 = run 2 with a joint 0.5 deg off;
    # run 6 = run 0 moved 3 mm: a different grasp
    p4 = palms[1].copy()
    p4[:3, 3] += [5e-4, 0, 0]
    p4[:3, :3] = p4[:3, :3] @ rot_axis_angle(np.array([0.0, 0, 1]), np.asarray(np.deg2rad(0.5)))
    j5 = joints[2].copy()
    j5[3] += np.deg2rad(0.5)
    p6 = palms[0].copy()
    p6[:3, 3] += [0, 3e-3, 0]
    palms = np.concatenate([palms, [p4, palms[2], p6]])
    joints = np.concatenate([joints, [joints[1], j5, joints[0]]])
    np.testing.assert_array_equal(group_labels(palms, joints), [0, 1, 2, 3, 1, 2, 6])
    assert count_distinct(palms, joints) == 5
    assert count_distinct(palms, joints, pos_tol=5e-3) == 4
    assert count_distinct(palms[:0], joints[:0]) == 0


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12))
def test_matches_scalar_reference(seed, n):
    rng = np.random.default_rng(seed)
    palms, joints = _grasps(rng, n)
    # duplicate a random subset, with perturbations around the tolerance
    k = rng.integers(0, n, size=n)
    dup_p = palms[k].copy()
    dup_p[:, :3, 3] += rng.normal(0, 7e-4, (n, 3))
    dup_j = joints[k] + rng.normal(0, 0.01, (n, 8))
    p, j = np.concatenate([palms, dup_p]), np.concatenate([joints, dup_j])
    assert count_distinct(p, j) == count_distinct_reference(p, j)


def test_eval_summary_counts_distinct_stable_runs():
    from fgs.eval.outcome import RunOutcome
    from fgs.eval.summary import summarize

    rng = np.random.default_rng(1)
    palms, joints = _grasps(rng, 2)
    nan3 = np.full((3, 3), np.nan)

    def run(k, stable):
        return RunOutcome(planned=True, rounds=1, plan_time_s=0.1, contacts=nan3,
                          contact_normals=nan3, realized=True, stable=stable,
                          palm2obj=palms[k], joints=joints[k])

    s = summarize([run(0, True), run(0, True), run(1, True), run(1, False)])
    assert s["stable_pct"] == 75.0 and s["distinct_stable"] == 2
    assert summarize([run(0, False)])["distinct_stable"] == 0

"""Line contacts (fgs.realize.extent): the segment kernel against its scalar twin, the ends
found on a known surface, and the Q they give a thin-plate pinch."""

from __future__ import annotations

import numpy as np
import pytest

from fgs.realize.extent import (
    PROBES,
    extent_contacts,
    line_ends,
    segment_lengths,
    segment_run,
    segment_run_reference,
)
from fgs.realize.surface import quality_function


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_run_matches_the_scalar_walk(seed):
    rng = np.random.default_rng(seed)
    on = rng.random((200, PROBES)) < rng.uniform(0.2, 0.95, (200, 1))
    lo, hi = segment_run(on)
    for f in range(len(on)):
        assert (lo[f], hi[f]) == segment_run_reference(on[f])
    mid = PROBES // 2
    full, lo_f, hi_f = np.ones((1, PROBES), bool), *segment_run(np.ones((1, PROBES), bool))
    assert (lo_f[0], hi_f[0]) == (0, PROBES - 1) and full.all()
    assert segment_run(~np.eye(1, PROBES, mid, dtype=bool))[0][0] == mid


class _Strip:
    """A world whose object is the strip |x| <= half, z <= 0 (its top face z = 0), the pads'
    frames the identity (across axis x)."""

    def __init__(self, half: float) -> None:
        self.half = half

    def link_frames(self, rows):
        return np.tile(np.eye(4), (len(rows), 1, 1))

    def surface_points(self, points, threshold):
        p = np.asarray(points, float)
        near = p.copy()
        near[:, 0] = np.clip(p[:, 0], -self.half, self.half)
        # above the strip or inside it: its top face is the nearest surface (unsigned)
        over = np.abs(p[:, 0]) <= self.half
        near[:, 2] = np.where(over, 0.0, np.minimum(p[:, 2], 0.0))
        d = np.linalg.norm(p - near, axis=1)
        far = d > threshold
        near[far] = np.nan
        return np.where(far, np.inf, d), near


def test_line_ends_stop_at_the_edge_of_a_flat_part():
    """On the strip's top face a 23 mm pad centred at x = c touches from max(c − 11.5, −half)
    to min(c + 11.5, half) (to the probes' spacing); a pad off the object has no segment."""
    width, half = 0.023, 0.008
    contacts = np.array([[0.0, 0.0, 0.0], [0.006, 0.01, 0.0], [np.nan] * 3])
    ends = line_ends(_Strip(half), [0, 1, 2], np.array([1.0, 0, 0]), width, contacts, 1e-4)
    step = width / (PROBES - 1)
    # the last probe on the face is within one spacing of the edge, and never past it
    want = np.array([[-half, half], [0.0, half]])
    want[1, 0] = max(0.006 - width / 2, -half)
    assert np.all(ends[:2, 0, 0] >= want[:, 0] - 1e-12)
    assert np.all(ends[:2, 1, 0] <= want[:, 1] + 1e-12)
    np.testing.assert_allclose(ends[:2, :, 0], want, atol=step)
    np.testing.assert_allclose(ends[:2, :, 1], np.repeat(contacts[:2, 1:2], 2, 1), atol=1e-12)
    np.testing.assert_allclose(ends[:2, :, 2], 0.0, atol=1e-12)
    assert np.isnan(ends[2]).all()
    np.testing.assert_allclose(segment_lengths(ends)[:2], ends[:2, 1, 0] - ends[:2, 0, 0])


def test_line_ends_stop_at_the_edges_of_the_pad():
    """On a wide strip a pad whose contact lies 6 mm off its centre line touches from edge to
    edge of the pad itself (±11.5 mm about its centre line), not 11.5 mm either side of the
    contact, which is what the probes give without the pad's origin."""
    width = 0.023
    contacts = np.array([[0.006, 0.0, 0.0]])
    args = (_Strip(0.05), [0], np.array([1.0, 0, 0]), width, contacts, 1e-4)
    ends = line_ends(*args, origin=np.zeros(3))
    np.testing.assert_allclose(ends[0, :, 0], [-width / 2, width / 2], atol=1e-12)
    free = line_ends(*args)
    np.testing.assert_allclose(free[0, :, 0], [0.006 - width / 2, 0.006 + width / 2], atol=1e-12)
    # on the narrow strip the object's edge comes first (to the probes' spacing on that side)
    narrow = line_ends(_Strip(0.008), *args[1:], origin=np.zeros(3))
    spacing = (width / 2 - 0.006) / (PROBES // 2)
    assert 0.008 - spacing <= narrow[0, 1, 0] <= 0.008


def test_line_ends_of_a_tilted_pad_shrink_to_the_contact():
    """A pad axis tilted out of the face leaves it at once: no segment beyond the contact."""
    axis = np.array([np.cos(0.3), 0.0, np.sin(0.3)])
    contacts = np.zeros((1, 3))
    ends = line_ends(_Strip(1.0), [0], axis, 0.023, contacts, 1e-4)
    np.testing.assert_allclose(ends[0], 0.0, atol=1e-12)


def test_line_contacts_close_a_pinch_that_point_contacts_do_not():
    """Two pads on top of a 4 mm plate and the thumb below, 5 mm off the line between them:
    with point contacts the thumb's push has an unbalanced moment no friction at a 2 mm lever
    can carry (Q = 0); with the three pads touching along 23 mm lines across it, the line's
    ends balance it (Q > 0). The line's contacts include the points', so Q only grows."""
    t, a, off, half = 0.004, 0.03, 0.005, 0.0115
    contacts = np.array([[-a, 0, t / 2], [a, 0, t / 2], [0, off, -t / 2]])
    normals = np.array([[0, 0, 1.0], [0, 0, 1.0], [0, 0, -1.0]])
    ends = contacts[:, None, :] + np.array([[0, -half, 0], [0, half, 0]])[None]
    quality = quality_function(np.zeros(3), 0.1, 0.5, 8)
    q_point = quality(contacts, normals)
    pos, nrm = extent_contacts(contacts, ends, normals)
    assert pos.shape == (9, 3) and nrm.shape == (9, 3)
    q_line = quality(pos, nrm)
    assert q_point == 0.0 < q_line
    # no length: the contacts alone
    pos0, _ = extent_contacts(contacts, np.repeat(contacts[:, None], 2, 1), normals)
    np.testing.assert_array_equal(pos0, contacts)

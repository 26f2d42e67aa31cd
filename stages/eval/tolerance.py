"""Positioning-error tolerance (paper Fig. 9) and the observed-surface share (Fig. 12), pure numpy.

Tolerance: every contact of a synthesized grasp is moved, independently, to a cloud point drawn
uniformly among those within ``radius`` of it (the cloud is a Poisson-disk sample, so uniform over
points is uniform over surface area). A perturbed grasp counts as stable when the quality Q of the
perturbed contacts (points and their normals) is > 0 — the paper's reading: "contacts ... can be
freely positioned within a certain range without losing stability"; the hand is not re-simulated.
The ball is Euclidean; to keep it on the same side of thin parts (wings, spoon) a neighbour whose
normal turns more than 90° away from the contact's normal is not a candidate.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fgs.quality.core import cone_wrenches, epsilon, epsilon_reference


def _candidates(tree: cKDTree, normals: np.ndarray, contact: np.ndarray, normal: np.ndarray,
                radius: float) -> np.ndarray:
    idx = np.asarray(tree.query_ball_point(contact, radius), dtype=np.int64)
    keep = idx[normals[idx] @ normal > 0]
    if len(keep) == 0:  # the contact itself is always a valid (unperturbed) choice
        keep = np.array([tree.query(contact)[1]], dtype=np.int64)
    return keep


def perturbed_contacts(contacts: np.ndarray, contact_normals: np.ndarray, points: np.ndarray,
                       normals: np.ndarray, radius: float, samples: int,
                       rng: np.random.Generator, tree: cKDTree | None = None) -> np.ndarray:
    """Indices (G, samples, c) into ``points`` of the perturbed contacts.

    contacts, contact_normals : (G, c, 3) m / unit outward, object frame
    points, normals : (n, 3) the object's cloud (m, unit outward); radius : m
    """
    tree = tree or cKDTree(points)
    g, c, _ = contacts.shape
    out = np.empty((g, samples, c), dtype=np.int64)
    for i in range(g):
        for j in range(c):
            cand = _candidates(tree, normals, contacts[i, j], contact_normals[i, j], radius)
            out[i, :, j] = cand[rng.integers(0, len(cand), samples)]
    return out


def perturbed_quality(contacts: np.ndarray, contact_normals: np.ndarray, points: np.ndarray,
                      normals: np.ndarray, centroid: np.ndarray, torque_scale: float,
                      radius: float, samples: int, rng: np.random.Generator,
                      mu: float = 0.5, k: int = 8) -> np.ndarray:
    """Q (G, samples) of randomly perturbed copies of G three-contact grasps.

    Cone wrenches are computed once per cloud point touched, then gathered per sample.
    """
    idx = perturbed_contacts(contacts, contact_normals, points, normals, radius, samples, rng)
    used, inverse = np.unique(idx, return_inverse=True)
    w = cone_wrenches(points[used], -normals[used], centroid, torque_scale, mu, k)
    grasp_w = w[inverse.reshape(idx.shape)]  # (G, S, 3, k, 6)
    q = epsilon(grasp_w.reshape(-1, *grasp_w.shape[2:]))
    return q.reshape(idx.shape[:2])


def perturbed_quality_reference(idx: np.ndarray, points: np.ndarray, normals: np.ndarray,
                                centroid: np.ndarray, torque_scale: float, mu: float = 0.5,
                                k: int = 8) -> np.ndarray:
    """Scalar reference: Q of each perturbed grasp ``idx`` (G, S, c) by qhull, one at a time."""
    out = np.empty(idx.shape[:2])
    for i in range(idx.shape[0]):
        for s in range(idx.shape[1]):
            sel = idx[i, s]
            out[i, s] = epsilon_reference(
                cone_wrenches(points[sel], -normals[sel], centroid, torque_scale, mu, k))
    return out


def observed_share(contacts: np.ndarray, observed: np.ndarray, tolerance: float) -> np.ndarray:
    """(G,) fraction of each grasp's contacts lying on the observed surface.

    contacts : (G, c, 3) m (NaN rows = a pad off the object, counted as not observed);
    observed : (n, 3) m, noise-free points of the scan; tolerance : m, max distance to one.
    """
    contacts = np.asarray(contacts, float)
    flat = contacts.reshape(-1, 3)
    ok = np.isfinite(flat).all(1)
    d = np.full(len(flat), np.inf)
    if ok.any() and len(observed):
        d[ok] = cKDTree(observed).query(flat[ok])[0]
    return (d <= tolerance).reshape(contacts.shape[:2]).mean(1)

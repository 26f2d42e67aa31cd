"""The 6-number code of a 3-contact set (docs/CONVENTIONS.md §4): what the reachability manifold indexes.

For finger pairs (1,2), (1,3), (2,3), in that order::

    code = [|p1-p2|/L_h, |p1-p3|/L_h, |p2-p3|/L_h, |n1-n2|, |n1-n3|, |n2-n3|]

Pair distances and normal differences do not change under a rigid motion of the contact set,
and flipping every normal (pad normals out of the pads vs. object normals out of the object)
leaves the normal terms unchanged, so a contact set on an object and the pads of a hand posture
that touches it have the same code. The finger order is fixed (F3 is the opposing thumb).
"""

from __future__ import annotations

import numpy as np

_I = np.array([0, 0, 1])
_J = np.array([1, 2, 2])


def contact_code(positions: np.ndarray, normals: np.ndarray, length_scale: float = 0.1) -> np.ndarray:
    """``(B, 6)`` codes of contact sets ``positions (B, 3, 3)`` m and unit ``normals (B, 3, 3)``
    (finger order F1, F2, F3; either all outward or all inward). ``(3, 3)`` inputs give (1, 6)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3, 3)
    n = np.asarray(normals, dtype=float).reshape(-1, 3, 3)
    if p.shape != n.shape:
        raise ValueError(f"positions {p.shape} and normals {n.shape} differ in shape")
    d = np.linalg.norm(p[:, _I] - p[:, _J], axis=-1) / length_scale
    e = np.linalg.norm(n[:, _I] - n[:, _J], axis=-1)
    return np.concatenate([d, e], axis=1)


def contact_code_reference(positions: np.ndarray, normals: np.ndarray,
                           length_scale: float = 0.1) -> np.ndarray:
    """Scalar reference of :func:`contact_code` for ONE contact set ``(3, 3)``: ``(6,)``."""
    pairs = ((0, 1), (0, 2), (1, 2))
    d = [float(np.sqrt(sum((positions[i][k] - positions[j][k]) ** 2 for k in range(3))))
         / length_scale for i, j in pairs]
    e = [float(np.sqrt(sum((normals[i][k] - normals[j][k]) ** 2 for k in range(3))))
         for i, j in pairs]
    return np.array(d + e)

"""The 6-number code of a 3-contact set (docs/CONVENTIONS.md §4): what the reachability manifold indexes.

For finger pairs (1,2), (1,3), (2,3), in that order::

    code = [|p1-p2|/L_h, |p1-p3|/L_h, |p2-p3|/L_h, |n1-n2|, |n1-n3|, |n2-n3|]

Pair distances and normal differences do not change under a rigid motion of the contact set,
and flipping every normal (pad normals out of the pads vs. object normals out of the object)
leaves the normal terms unchanged, so a contact set on an object and the pads of a hand posture
that touches it have the same code. The finger order is fixed (F3 is the opposing thumb).

That code keeps 6 of the 9 numbers that fix three contacts with normals up to a rigid motion:
it loses the angles between each normal and the contact triangle, so two sets with nearly the
same code can need very different hand postures. :func:`complete_code` (``reach.code:
complete``, our extension) keeps all 9: the triangle's side lengths and each normal written in
the triangle's own frame (x along p1→p2, z along the triangle's normal (p2−p1)×(p3−p1)). Its
normals are the **inward** ones (the pads' normals point the same way), so an object contact
set is coded from −(outward normals); :class:`fgs.reach.query.ReachIndex` does that.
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


#: numbers per code of each kind (``reach.code``)
CODE_SIZES = {"paper": 6, "complete": 12}


def triangle_frame(positions: np.ndarray) -> np.ndarray:
    """``(B, 3, 3)`` rows = the triangle frame's axes (x along p1→p2, z the triangle normal) of
    ``positions (B, 3, 3)``; a degenerate triangle gets an arbitrary but finite frame."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3, 3)
    e1 = p[:, 1] - p[:, 0]
    e1 = e1 / np.maximum(np.linalg.norm(e1, axis=-1, keepdims=True), 1e-12)
    e3 = np.cross(e1, p[:, 2] - p[:, 0])
    n3 = np.linalg.norm(e3, axis=-1, keepdims=True)
    # Collinear contacts: any direction normal to e1 will do (the code is then ill-conditioned).
    alt = np.cross(e1, np.where(np.abs(e1[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    e3 = np.where(n3 > 1e-12, e3 / np.maximum(n3, 1e-12), alt / np.linalg.norm(alt, axis=-1,
                                                                               keepdims=True))
    return np.stack([e1, np.cross(e3, e1), e3], axis=1)


def complete_code(positions: np.ndarray, inward_normals: np.ndarray,
                  length_scale: float = 0.1) -> np.ndarray:
    """``(B, 12)`` rigid-invariant codes: the 3 pair distances / L_h (as in :func:`contact_code`)
    and the 3 inward normals' components in :func:`triangle_frame` (F1, F2, F3 × x, y, z)."""
    p = np.asarray(positions, dtype=float).reshape(-1, 3, 3)
    n = np.asarray(inward_normals, dtype=float).reshape(-1, 3, 3)
    if p.shape != n.shape:
        raise ValueError(f"positions {p.shape} and normals {n.shape} differ in shape")
    d = np.linalg.norm(p[:, _I] - p[:, _J], axis=-1) / length_scale
    local = np.einsum("bki,bfi->bfk", triangle_frame(p), n)
    return np.concatenate([d, local.reshape(-1, 9)], axis=1)


def complete_code_reference(positions: np.ndarray, inward_normals: np.ndarray,
                            length_scale: float = 0.1) -> np.ndarray:
    """Scalar reference of :func:`complete_code` for ONE contact set ``(3, 3)``: ``(12,)``."""
    p = [np.asarray(x, float) for x in positions]
    d = [float(np.linalg.norm(p[i] - p[j])) / length_scale for i, j in ((0, 1), (0, 2), (1, 2))]
    x = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
    z = np.cross(x, p[2] - p[0])
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.array(d + [float(np.dot(a, nn)) for nn in inward_normals for a in (x, y, z)])


def code_of(kind: str, positions: np.ndarray, inward_normals: np.ndarray,
            length_scale: float = 0.1) -> np.ndarray:
    """The ``kind`` code (``paper`` or ``complete``) of contact sets with **inward** normals
    (pad normals, or −object normals); the paper's code does not mind the sign."""
    if kind == "paper":
        return contact_code(positions, inward_normals, length_scale)
    if kind == "complete":
        return complete_code(positions, inward_normals, length_scale)
    raise ValueError(f"unknown contact code {kind!r} ({', '.join(CODE_SIZES)})")

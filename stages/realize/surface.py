"""The true mesh as realization sees it: outward normals at contact points, mass properties.

:class:`SurfaceNormals` answers "what is the object's outward normal at this point" with the
normal of the closest triangle (open3d's closest-point query over the mesh), oriented by the
mesh's winding (:func:`fgs.geometry.sampling.outward_winding_sign`). :func:`mass_properties`
is the fallback centre of mass / torque scale when no cloud is at hand: the centroid of a
uniform surface sample (area-weighted triangle centroids), as the paper's cloud centroid.
"""

from __future__ import annotations

import numpy as np

from fgs.geometry.sampling import outward_winding_sign


class SurfaceNormals:
    """``normals(points (n,3) m) -> (n,3)`` unit outward normals of the closest triangles."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import open3d as o3d

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)),
                                  o3d.core.Tensor(np.asarray(faces, np.uint32)))
        self._sign = outward_winding_sign(np.asarray(vertices, float), np.asarray(faces))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        q = self._o3d.core.Tensor(np.asarray(points, np.float32).reshape(-1, 3))
        n = self._scene.compute_closest_points(q)["primitive_normals"].numpy().astype(float)
        n *= self._sign
        return n / np.linalg.norm(n, axis=1, keepdims=True)


    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(distance (n,) m, closest (n, 3) m)``: each point's distance to the mesh
        (unsigned) and the mesh point nearest it, in one batched query."""
        p = np.asarray(points, float).reshape(-1, 3)
        q = self._o3d.core.Tensor(p.astype(np.float32))
        near = self._scene.compute_closest_points(q)["points"].numpy().astype(float)
        return np.linalg.norm(p - near, axis=1), near


def mass_properties(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """``(centroid (3,) m, radius m)``: area-weighted surface centroid and the largest vertex
    distance from it (the paper's c and the torque scale λ = L)."""
    tri = np.asarray(vertices, float)[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    c = (area[:, None] * tri.mean(1)).sum(0) / area.sum()
    return c, float(np.linalg.norm(np.asarray(vertices) - c, axis=1).max())


def quality_function(centroid: np.ndarray, torque_scale: float, friction: float, edges: int):
    """``quality(positions (3,3), outward normals (3,3)) -> Q``: the planner's ε
    (:mod:`fgs.quality.core`) with inward normals −n."""
    from fgs.quality.core import cone_wrenches, epsilon

    c = np.asarray(centroid, float)

    def quality(positions: np.ndarray, outward: np.ndarray) -> float:
        w = cone_wrenches(positions, -np.asarray(outward), c, torque_scale, friction, edges)
        return float(epsilon(w[None])[0])

    return quality

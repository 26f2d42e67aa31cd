"""Rerun view of ``fgs realize`` (paper Fig. 8 and Fig. 13 right).

Entities (object frame, m):

* ``object/mesh``                 — the true object mesh (static);
* ``grasp/hand``                  — the hand at the run's final pose (collision shapes), on the
  ``run`` timeline, one step per run (the last attempt when no round realized);
* ``grasp/synthesized``           — the hypothesis' contacts, red, with normals;
* ``grasp/realized``              — the realized contacts, green, with object normals;
* ``grasp/status``                — a text line: stable or the failure reason;
* ``descent/error_mm``            — mean contact error per descent iteration, timeline
  ``descent_iter``, one series per run (``descent/error_mm/run_<i>``).
"""

from __future__ import annotations

import numpy as np

RED = (230, 40, 40)
GREEN = (40, 200, 60)
GREY = (180, 180, 185)


def log_object(rec, vertices: np.ndarray, faces: np.ndarray) -> None:
    import rerun as rr

    rec.log("object", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("object/mesh", rr.Mesh3D(vertex_positions=np.asarray(vertices, np.float32),
                                     triangle_indices=np.asarray(faces, np.uint32),
                                     albedo_factor=GREY), static=True)


def log_grasps(rec, hand, grasps, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Log a :class:`fgs.artifacts.grasps.GraspSet` realized on the mesh ``vertices, faces``."""
    import rerun as rr

    from fgs.viz.hand import log_hand

    log_object(rec, vertices, faces)
    for i, run in enumerate(grasps.runs):
        if not run.attempts:
            continue
        att = run.final if run.final is not None else run.attempts[-1]
        rec.set_time("run", sequence=i)
        frames = hand.fk(np.asarray(att.joints)[None]).link_frames[0]
        log_hand(rec, "grasp/hand", hand, frames, att.palm2obj)
        rec.log("grasp/synthesized", rr.Arrows3D(
            origins=att.targets, vectors=0.02 * att.target_normals, colors=RED,
            radii=0.001))
        rec.log("grasp/synthesized/points", rr.Points3D(att.targets, colors=RED, radii=0.003))
        ok = np.isfinite(att.contacts).all(1)
        rec.log("grasp/realized", rr.Arrows3D(
            origins=att.contacts[ok], vectors=0.02 * att.normals[ok], colors=GREEN, radii=0.001))
        rec.log("grasp/realized/points", rr.Points3D(att.contacts[ok], colors=GREEN, radii=0.003))
        status = "stable" if att.stable else (att.reason or "realized, Q = 0")
        rec.log("grasp/status", rr.TextLog(f"run {i} round {att.round}: {status} (Q = {att.q:.4f})"))
        for k, e in enumerate(att.error_trace):
            rec.set_time("descent_iter", sequence=k)
            rec.log(f"descent/error_mm/run_{i}", rr.Scalars(1e3 * float(e)))
        rec.reset_time()

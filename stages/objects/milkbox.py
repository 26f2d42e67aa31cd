"""The Milk Box of the paper: a 1 l gable-top carton, 70 x 70 x 195 mm, generated in numpy.

The paper's milk box is a real carton; we model the usual 1 l gable-top shape: a square
70 x 70 mm body, a gable roof rising to a ridge, and the sealed fin on top of the ridge, 195 mm
overall. Frame: base centred on the origin, +z up, ridge along x; metres.
"""

from __future__ import annotations

import numpy as np

WIDTH = 0.070
HEIGHT = 0.195
FIN = 0.010  # sealed fin height above the ridge
ROOF = 0.035  # gable height from the top of the body to the ridge
FIN_THICK = 0.004


def milk_box_mesh() -> tuple[np.ndarray, np.ndarray]:
    """Vertices (v, 3) float64 m and triangles (f, 3) int64, watertight, outward winding."""
    h = WIDTH / 2
    body = HEIGHT - FIN - ROOF
    ridge = body + ROOF
    t = FIN_THICK / 2
    v = np.array(
        [
            [-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0],            # 0-3 base
            [-h, -h, body], [h, -h, body], [h, h, body], [-h, h, body],  # 4-7 top of body
            [-h, -t, ridge], [h, -t, ridge], [h, t, ridge], [-h, t, ridge],  # 8-11 ridge
            [-h, -t, HEIGHT], [h, -t, HEIGHT], [h, t, HEIGHT], [-h, t, HEIGHT],  # 12-15 fin top
        ],
        dtype=float,
    )
    quads = [
        (0, 3, 2, 1),  # bottom (-z)
        (0, 1, 5, 4),  # -y side
        (1, 2, 6, 5),  # +x side
        (2, 3, 7, 6),  # +y side
        (3, 0, 4, 7),  # -x side
        (4, 5, 9, 8),  # roof -y
        (6, 7, 11, 10),  # roof +y
        (8, 9, 13, 12),  # fin -y
        (10, 11, 15, 14),  # fin +y
        (12, 13, 14, 15),  # fin top
        (9, 10, 14, 13),  # fin +x end
        (11, 8, 12, 15),  # fin -x end
    ]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    # Gable ends: pentagons at x = +h and x = -h (body top edge, ridge), as triangles.
    tris += [(5, 6, 10), (5, 10, 9)]  # +x gable
    tris += [(7, 4, 8), (7, 8, 11)]  # -x gable
    return v, np.asarray(tris, dtype=np.int64)

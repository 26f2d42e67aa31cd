"""The paper's reported numbers (Hang, Stork & Kragic, IROS 2014, §V), for side-by-side tables.

``None`` marks a value that is not reported or not readable in our copy of the paper (an OCR
text). Keys: (object, fingertip size).
"""

from __future__ import annotations

#: Fig. 6: (object, size) -> (units |Omega|, stable %, mean rounds, time per round s)
TABLE: dict[tuple[str, str], tuple[int | None, float | None, float | None, float | None]] = {
    ("bunny", "r1"): (293, 100.0, 1.64, 6.03),
    ("plane", "r1"): (579, 75.0, 3.16, 8.35),
    ("plane", "r2"): (96, 89.0, 3.98, 5.97),
    ("waschmittel", "r1"): (4236, 95.0, 1.51, 17.25),
    ("waschmittel", "r2"): (644, None, 1.25, 9.13),
    ("cup", "r1"): (3068, 98.0, 1.42, 13.00),
    ("cup", "r2"): (730, 97.0, 1.51, 8.19),
    ("spoon", "r1"): (91, 88.0, 1.83, 8.22),
    ("spoon", "r2"): (49, None, None, None),
    ("milk_box", "r1"): (3936, 100.0, 2.69, 13.68),
    ("milk_box", "r2"): (842, 100.0, 3.73, 9.98),
}

#: Fig. 11 (noisy scans, fingertip r1): object -> (units, stable %, mean rounds, time per round s)
NOISY: dict[str, tuple[int, float, float, float]] = {
    "bunny": (122, 92.0, 2.12, 7.63),
    "plane": (111, 83.0, 4.16, 7.24),
    "waschmittel": (562, 90.0, 2.05, 9.75),
}

#: Fig. 9 reports bars (mean ± std of % stable perturbed grasps within 1 and 2 fingertip sizes)
#: for bunny, plane and waschmittel; the bar heights are not readable in our copy. The text says
#: "neighbors of synthesized stable grasps remain stable with high probabilities".
TOLERANCE_NOTE = ("bar heights not readable in our copy; the paper states that neighbours of "
                  "synthesized stable grasps remain stable with high probabilities")

#: Fig. 13: 4 levels x 100 hill-climbing iterations (x axis 0..400); the contact-error curve of
#: the descent spans ~25 iterations and "is generally decreasing ... occasionally overshooting".
CURVES_ITERATIONS = 400
DESCENT_ITERATIONS = 25


def table_row(obj: str, size: str) -> tuple[int | None, float | None, float | None, float | None]:
    return TABLE.get((obj, size), (None, None, None, None))

"""``reach`` artifact: the sampled reachability manifold of one hand (written by ``fgs reach``).

Layout (root attributes as in :mod:`fgs.artifacts.core`, plus the ones below). K = samples.

==========================  =============  =======  =====================================
path                        shape          dtype    meaning
==========================  =============  =======  =====================================
``/`` attr ``hand``         str                     hand name
``/`` attr ``length_scale`` float                   L_h, m, of the codes
``/samples/joints``         (K, 8)         float64  rad, ``fgs.hand.JOINT_NAMES`` order
``/samples/pad_centres``    (K, 3, 3)      float64  m, palm frame, fingers F1, F2, F3: the
                                                    contact points (pad centres by default)
``/samples/pad_normals``    (K, 3, 3)      float64  unit, palm frame, out of the finger surface
``/samples/codes``          (K, 6|12)      float64  ``code`` paper: [|p1-p2|, |p1-p3|, |p2-p3|]
                                                    / L_h and [|n1-n2|, |n1-n3|, |n2-n3|];
                                                    complete: the distances and the 9
                                                    normal components in the triangle frame
``/`` attr ``code``         str                     ``paper`` or ``complete``
                                                    (:mod:`fgs.reach.code`; absent: paper)
``/samples/local_points``   (K, 3, 3)      float64  m, each contact in its distal link's
                                                    frame (only when contact_region is not
                                                    ``pad_centre``)
``/samples/local_normals``  (K, 3, 3)      float64  unit, the same, contact normals
``/`` attr ``contact_region`` str                   ``pad_centre``, ``pad`` or ``pad_and_tip``
``/stats`` attr ``drawn``   int                     postures drawn to keep the K samples
``/stats`` attr ``fitted``  int                     how many of the K (the last) are tip-pinch
                                                    samples fitted to generated slabs
                                                    (:mod:`fgs.reach.pinch`; absent: 0)
``/stats/reasons``          (R,)           str      rejection reasons (``REASONS[1:]``)
``/stats/rejected``         (R,)           int64    postures rejected for each reason
==========================  =============  =======  =====================================

The palm frame is the hand file's (origin on the mounting face, +z towards the object). The
kd-tree of :class:`fgs.reach.query.ReachIndex` is not stored: it is rebuilt on load. The hand
file is an input (role ``hand``): editing it makes the artifact stale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgs.artifacts.core import (
    Provenance,
    attr_str,
    open_artifact,
    read_array,
    require,
    write_array,
    write_artifact,
)
from fgs.errors import ArtifactError
from fgs.reach.code import CODE_SIZES
from fgs.reach.core import ReachSet

KIND = "reach"
SCHEMA_VERSION = 1


def write(path: str | Path, record: ReachSet, provenance: Provenance) -> Path:
    def fill(f) -> None:
        f.attrs["hand"] = record.hand
        f.attrs["length_scale"] = float(record.length_scale)
        g = f.create_group("samples")
        write_array(g, "joints", record.joints, unit="rad", doc="fgs.hand.JOINT_NAMES order")
        write_array(g, "pad_centres", record.pad_centres, unit="m", frame="palm")
        write_array(g, "pad_normals", record.pad_normals, unit="1", frame="palm")
        write_array(g, "codes", record.codes, unit="1", doc=f"{record.code} contact code (fgs.reach.code)")
        f.attrs["contact_region"] = record.contact_region
        f.attrs["code"] = record.code
        if record.local_points is not None and record.local_normals is not None:
            write_array(g, "local_points", record.local_points, unit="m", frame="distal link")
            write_array(g, "local_normals", record.local_normals, unit="1", frame="distal link")
        s = f.create_group("stats")
        s.attrs["drawn"] = int(record.drawn)
        s.attrs["fitted"] = int(record.fitted)
        reasons = list(record.rejected)
        s.create_dataset("reasons", data=np.array(reasons, dtype="S"))
        write_array(s, "rejected", np.array([record.rejected[r] for r in reasons], np.int64))

    return write_artifact(path, KIND, SCHEMA_VERSION, provenance, fill)


def read(path: str | Path, check_fresh: bool = True) -> tuple[ReachSet, Provenance]:
    """The :class:`ReachSet` and provenance of a reach artifact."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=check_fresh) as (f, prov):
        if "samples" not in f or "stats" not in f:
            raise ArtifactError(f"{path}: reach artifact without /samples or /stats")
        g, s = f["samples"], f["stats"]
        joints = read_array(g, "joints", float)
        centres = read_array(g, "pad_centres", float)
        normals = read_array(g, "pad_normals", float)
        codes = read_array(g, "codes", float)
        k = joints.shape[0]
        code = attr_str(f.attrs, "code", "paper")
        if code not in CODE_SIZES:
            raise ArtifactError(f"{path}: unknown contact code {code!r} (expected one of "
                                f"{', '.join(CODE_SIZES)})")
        if (joints.shape != (k, 8) or centres.shape != (k, 3, 3) or normals.shape != (k, 3, 3)
                or codes.shape != (k, CODE_SIZES[code])):
            raise ArtifactError(f"{path}: reach datasets have inconsistent shapes")
        for name, arr in (("joints", joints), ("pad_centres", centres), ("pad_normals", normals),
                          ("codes", codes)):
            require(arr, f"{path}: /samples/{name}", finite=True)
        if k == 0:
            raise ArtifactError(f"{path}: the reach set holds no samples")
        local_p = read_array(g, "local_points", float) if "local_points" in g else None
        local_n = read_array(g, "local_normals", float) if "local_normals" in g else None
        for arr in (local_p, local_n):
            if arr is not None and arr.shape != (k, 3, 3):
                raise ArtifactError(f"{path}: reach local contact datasets have the wrong shape")
        reasons = [r.decode() if isinstance(r, bytes) else str(r)
                   for r in read_array(s, "reasons")]
        rejected = read_array(s, "rejected", np.int64)
        record = ReachSet(
            joints=joints, pad_centres=centres, pad_normals=normals, codes=codes,
            drawn=int(s.attrs.get("drawn", k)),
            rejected={r: int(n) for r, n in zip(reasons, rejected, strict=True)},
            length_scale=float(f.attrs.get("length_scale", 0.1)),
            hand=attr_str(f.attrs, "hand"),
            contact_region=attr_str(f.attrs, "contact_region", "pad_centre"),
            local_points=local_p,
            local_normals=local_n,
            code=code,
            fitted=int(s.attrs.get("fitted", 0)),
        )
        if not 0 <= record.fitted <= k:
            raise ArtifactError(f"{path}: /stats fitted = {record.fitted}, expected 0..{k}")
    return record, prov


def summary(path: str | Path) -> dict:
    """Headline figures for ``fgs inspect``: n_samples, acceptance_rate, hand, ..."""
    with open_artifact(path, KIND, (SCHEMA_VERSION,), check_fresh=False) as (f, _):
        k = int(f["samples/joints"].shape[0])
        drawn = int(f["stats"].attrs.get("drawn", k))
        fitted = int(f["stats"].attrs.get("fitted", 0))
        reasons = [r.decode() if isinstance(r, bytes) else str(r) for r in f["stats/reasons"][()]]
        rejected = [int(n) for n in f["stats/rejected"][()]]
        return {
            "hand": attr_str(f.attrs, "hand"),
            "n_samples": k,
            "drawn": drawn,
            "acceptance_rate": (k - fitted) / drawn if drawn else 0.0,
            "rejected": dict(zip(reasons, rejected, strict=True)),
            "length_scale": float(f.attrs.get("length_scale", 0.1)),
            "contact_region": attr_str(f.attrs, "contact_region", "pad_centre"),
            "fitted": fitted,
        }

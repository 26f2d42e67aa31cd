"""fgs.artifacts: the only code that talks to h5py.

``core`` holds what every artifact shares (provenance, atomic writes, checks); each kind has its
own module whose docstring documents its layout: ``fingertips``, ``hierarchy``, ``reach``,
``plans``, ``grasps``, ``scan``, ``evalresults``, ``batch``. Each kind module defines ``KIND``,
``SCHEMA_VERSION``, ``write(path, record, provenance)``, ``read(path) -> (record, provenance)``
and ``summary(path) -> dict`` (used by ``fgs inspect``).
"""

#: kind -> module implementing it
KIND_MODULES = {
    "fingertips": "fgs.artifacts.fingertips",
    "hierarchy": "fgs.artifacts.hierarchy",
    "reach": "fgs.artifacts.reach",
    "plans": "fgs.artifacts.plans",
    "grasps": "fgs.artifacts.grasps",
    "scan": "fgs.artifacts.scan",
    "eval": "fgs.artifacts.evalresults",
    "batch": "fgs.artifacts.batch",
}

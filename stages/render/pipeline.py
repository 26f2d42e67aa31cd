"""``fgs render`` without the CLI: a grasps.h5 -> one PNG per chosen grasp, and a panel."""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

import numpy as np

from fgs.artifacts.core import write_atomic
from fgs.errors import InputError

log = logging.getLogger(__name__)


def _write_png(path: Path, rgb: np.ndarray) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return write_atomic(path, lambda tmp: plt.imsave(tmp, rgb, format="png"))


def render_file(grasps_path: str | Path, out_dir: str | Path, *, stable_only: bool = True,
                limit: int | None = None, mesh: str | Path | None = None,
                size: tuple[int, int] = (480, 360), distinct: bool = False) -> list[Path]:
    """Write ``out_dir/run<i>.png`` for the chosen grasp of each run (stable ones only unless
    ``stable_only`` is False; with ``distinct`` only the first run of each distinct grasp,
    :mod:`fgs.realize.distinct`; the first ``limit``); returns the paths."""
    from fgs.artifacts import grasps as artifact
    from fgs.hand import load_hand
    from fgs.hand.urdf import write_urdf
    from fgs.objects.load import load_object
    from fgs.render.core import grasp_camera, marked
    from fgs.render.scene import render_grasp

    grasps, prov = artifact.read(grasps_path, check_fresh=False)
    obj = dict(prov.object)
    mesh_path = Path(mesh) if mesh is not None else Path(str(obj.get("path", "")))
    if not mesh_path.is_file():
        raise InputError(f"the grasps' object mesh {mesh_path} is missing; pass --mesh FILE")
    geom = load_object(mesh_path, float(obj.get("scale", 1.0)))
    if not geom.is_mesh:
        raise InputError(f"{mesh_path} is a point cloud; pictures need the object's mesh")
    hand = load_hand(grasps.hand)
    chosen = [(i, r.final) for i, r in enumerate(grasps.runs)
              if r.final is not None and (r.stable or not stable_only)]
    if distinct and chosen:
        from fgs.realize.distinct import group_labels

        labels = group_labels(np.array([rz.palm2obj for _, rz in chosen]),
                              np.array([rz.joints for _, rz in chosen]))
        chosen = [c for k, c in enumerate(chosen) if labels[k] == k]
    chosen = chosen[:limit]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    with tempfile.TemporaryDirectory(prefix="fgs-render-") as tmp:
        urdf = write_urdf(hand, Path(tmp) / f"{hand.name}.urdf")
        for i, rz in chosen:
            cam = grasp_camera(hand, geom.vertices, rz.palm2obj, rz.joints, *size)
            pic = render_grasp(urdf, hand.joint_names, geom.vertices, geom.faces, rz.palm2obj,
                               rz.joints, cam)
            paths.append(_write_png(out_dir / f"run{i:03d}.png",
                                    marked(pic.rgb, cam, rz.targets, rz.contacts)))
            log.info("rendered run %d", i)
    return paths


def panel(pngs: list[Path], out: str | Path, title: str = "", cols: int = 4) -> Path:
    """One figure of up to ``cols`` pictures per row (the report's Fig. 7-like panels)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not pngs:
        raise InputError("no pictures to put in a panel")
    cols = min(cols, len(pngs))
    rows = -(-len(pngs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.5 * rows + (0.4 if title else 0)),
                             squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, p in zip(axes.ravel(), pngs, strict=False):
        ax.imshow(plt.imread(p))
        ax.set_title(Path(p).stem, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    try:
        return write_atomic(out, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    finally:
        plt.close(fig)

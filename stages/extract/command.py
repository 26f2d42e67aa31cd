"""``fgs extract OBJECT -o fingertips.h5``: an object's fingertip units (docs/CONVENTIONS.md §1–2)."""

from __future__ import annotations

from pathlib import Path

import click

from fgs.cliutil import config_options, echo_kv, output_option, record_option, recording


@click.command("extract")
@click.argument("object_spec", metavar="OBJECT")
@output_option()
@click.option("--fingertip", default=None, metavar="r1|r2|METRES",
              help="Fingertip size: a name from pipeline.yaml `fingertips` or a radius in m "
                   "(default: extract.fingertip).")
@click.option("--viewpoint", default=None, metavar="X,Y,Z",
              help="Sensor position (m, object frame) to orient the estimated normals of a "
                   "cloud without normals (default: consistent orientation, outward).")
@click.option("--intrinsics", default=None, metavar="CAMERA.json",
              help="OBJECT is a depth image (16-bit PNG in mm or float .npy in m) seen by this "
                   "camera: width, height, fx, fy, cx, cy (open3d / ROS CameraInfo JSON too).")
@click.option("--extrinsics", default=None, metavar="POSE.json",
              help="The depth camera's pose, {\"cam2obj\": 4x4} (default: the camera frame).")
@record_option
@config_options
def command(object_spec: str, output: Path, fingertip: str | None, viewpoint: str | None,
            intrinsics: str | None, extrinsics: str | None, record: Path | None, cfg) -> None:
    """Sample OBJECT (a catalogue name, a mesh/cloud file or a depth image) and extract its
    fingertip units."""
    from fgs.registry import run_extract

    eye = None
    if viewpoint is not None:
        try:
            eye = [float(v) for v in viewpoint.split(",")]
        except ValueError:
            eye = []
        if len(eye) != 3 or not all(abs(v) <= 1e3 for v in eye):
            raise click.BadParameter(f"{viewpoint!r} is not X,Y,Z in metres (finite, within 1 km)",
                                     param_hint="--viewpoint")
    with recording(record, "fgs extract") as rec:
        ran = run_extract(cfg, object_spec, output, fingertip, viewpoint=eye,
                          intrinsics=intrinsics, extrinsics=extrinsics)
        space, provenance = ran.record, ran.provenance
        label, radius = ran.info["label"], ran.info["radius"]
        if rec is not None:
            from fgs.viz.extract import log_fingertip_space

            log_fingertip_space(rec, space)
    counts = space.reason_counts()
    echo_kv([
        ("object", provenance.object.get("name", object_spec)),
        ("fingertip", f"{label} (r = {radius * 1e3:.4g} mm, spacing {space.spacing * 1e3:.4g} mm)"),
        ("cloud", f"{len(space.points)} points, normals: {space.normals_source}"),
        ("candidates", len(space.candidates)),
        ("units", space.n_units),
        ("support", ", ".join(f"{k} {v}" for k, v in space.support_counts().items())
         + (" (convex ridges added: without them no triple of units closes)"
            if space.ridge_fallback else "")
         + (f" (+ {len(space.reserve_positions)} convex-ridge units in reserve, for fgs plan "
            "when no grasp of these passes)" if len(space.reserve_positions) else "")),
        ("rejected", ", ".join(f"{k} {v}" for k, v in counts.items() if k != "accepted")),
        ("written", output),
    ])

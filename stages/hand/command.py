"""``fgs hand``: work with hand descriptions (write the URDF, print forward kinematics)."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np

from fgs.hand.model import JOINT_NAMES, load_hand


@click.group("hand")
def command() -> None:
    """Hand descriptions (data/hands/NAME.yaml): write the URDF, show FK."""


@command.command("urdf")
@click.argument("name", default="barrett_bh8_282")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="URDF file to write.")
def urdf_cmd(name: str, output: Path) -> None:
    """Write the URDF of hand NAME (or a .yaml path) to -o FILE."""
    from fgs.hand.urdf import write_urdf

    hand = load_hand(name)
    write_urdf(hand, output)
    click.echo(f"wrote {output} ({hand.name}: {hand.n_links} links, {len(hand.joints)} joints)",
               err=True)


@command.command("fk")
@click.argument("name", default="barrett_bh8_282")
@click.option("--spread", type=float, default=0.0, show_default=True, help="Spread, degrees.")
@click.option("--proximal", type=float, nargs=3, default=(0.0, 0.0, 0.0), show_default=True,
              help="Proximal angles of F1 F2 F3, degrees; distal = coupled (1/3).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def fk_cmd(name: str, spread: float, proximal: tuple[float, float, float], as_json: bool) -> None:
    """Print pad centres (mm) and normals of hand NAME in a coupled posture."""
    from fgs.hand.coupling import coupled_joints

    hand = load_hand(name)
    q = coupled_joints(hand, np.radians([spread]), np.radians([proximal]))
    pose = hand.fk(q)
    out = {
        "joints_deg": dict(zip(JOINT_NAMES, np.degrees(q[0]).round(4).tolist(), strict=True)),
        "pad_centres_mm": (pose.pad_centres[0] * 1000).round(3).tolist(),
        "pad_normals": pose.pad_normals[0].round(6).tolist(),
        "self_collision": bool(hand.self_collision(pose.link_frames)[0]),
    }
    if as_json:
        click.echo(json.dumps(out, indent=2))
        return
    for f, c, n in zip(hand.fingers, out["pad_centres_mm"], out["pad_normals"], strict=True):
        click.echo(f"{f.name}: centre {c} mm, normal {n}")
    click.echo(f"self collision: {out['self_collision']}")

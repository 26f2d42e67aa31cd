"""Configuration of ``fgs realize`` (the ``realize`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class RealizeConfig:
    """Realization of planned grasps in pybullet (docs/CONVENTIONS.md §7)."""

    open_steps: int = param(10, "proportional steps used to open colliding fingers", ge=1, le=10_000)
    open_mode: str = param(
        "joint", "how a colliding finger opens: drive = the motor runs back (distal follows at the "
        "coupling ratio, closing retraces the plan's posture); joint = both joints scale to 0",
        choices=("drive", "joint"))
    pad_open_depth: float = param(1e-6, "step 2 opens a finger whose pad (distal link) lies deeper than this (m) in the object, or any of whose other links penetrates at all", ge=1e-6, le=0.01)
    # 0.5 mm = plan.pad_penetration: the plan passes pads resting that deep in the cloud
    # (docs/realize.md, "Pads the plan let rest in the object").
    keep_depth: float = param(
        0.0005, "when the realized grasp is not stable and a finger was opened only for a pad "
        "no deeper than this (m) in the object, realize the hypothesis again with such pads "
        "kept where the plan put them, and take that if it is stable (both attempts' time "
        "counts); <= pad_open_depth: never", ge=0, le=0.01)
    close_step_deg: float = param(1.0, "proximal increment per closing step, degrees (>= 0.01: a closing sweep stays under ~20 000 steps)", ge=0.01, le=45)
    descent_iters: int = param(50, "gradient-descent iterations on palm pose and joints", ge=0, le=100_000)
    descent_step: float = param(0.5, "initial gradient-descent step size (x -= step * grad, unitless)", gt=0)
    descent_tolerance: float = param(
        0.0005, "descent stops once the mean contact error is below this (m) and nothing penetrates", gt=0
    )
    contact_distance: float = param(0.001, "a link closer than this to the object (m) touches it", gt=0)
    max_penetration: float = param(0.001, "max penetration of a stable grasp (m)", ge=0)
    # 2 cm by default: bunny r1 stable 75 -> 85 % (20 runs), cup / milk box / waschmittel unchanged.
    align_backoff: float = param(
        0.02, "when the aligned palm or a knuckle is inside the object, withdraw the palm along its "
        "approach axis in 2 mm steps up to this far (m) before giving the round up; 0 = the "
        "paper's procedure", ge=0, le=0.1)
    # sampled by default since the plan's final check fits the hand: the descent keeps the
    # fitted finger points on the contacts instead of moving a flush pad's patch centre there
    # (milk box r2, 20 runs: 75 -> 100 % stable; docs/fit.md).
    keep_closed: bool = param(True, "when the descent ends in a grasp that is not stable but the closed hand (step 3) was, keep the closed hand (the descent refines a grasp and may not lose it)")
    contact_normal: str = param(
        "simulator", "the object normal Q of a realized grasp is computed with: mesh = the "
        "outward normal of the mesh triangle closest to the contact (either face's where a pad "
        "rests on an edge of the mesh); simulator = that normal, except where the simulator's "
        "direction of closest approach between pad and object, along which the contact pushes, "
        "is more than 10 deg from it (a crease, a corner, a triangle wound the wrong way): there "
        "the simulator's",
        choices=("simulator", "mesh"))
    # point by default: against the dynamic hold test the line model agreed on 16 more of 343
    # grasps of generated shapes (12 of them a thin disc's), as well on the catalogue, and on 2
    # fewer of 29 of three thin YCB tools (docs/realize.md, "Line contacts")
    contact_extent: str = param(
        "point", "what a pad's contact is for Q of a realized grasp, which decides stable: "
        "point = the contact point alone (the simulator's closest point, the paper's model); "
        "line = also the ends of the segment across the pad through it that lies on the "
        "object (within extent_tolerance: the pad's surface is straight across its width, so "
        "on a flat part or along a cylinder it touches along a line); the record keeps the "
        "segments either way, and the line model's Q where it may decide (with point: where "
        "the point model's Q is 0; elsewhere its verdict is the point model's)",
        choices=("point", "line"))
    extent_tolerance: float = param(
        1e-4, "the line model: a point across the pad lies on the object when it is within "
        "this (m) of the surface, beyond the contact's own distance", gt=0, le=0.005)
    contact_point: str = param(
        "sampled", "what the descent brings onto each synthesized contact: touch = wherever the "
        "distal link touches the object; sampled = also the finger point the plan's final "
        "check put there (the fit's, else the reach sample's), weighted by sampled_weight",
        choices=("touch", "sampled"))
    sampled_weight: float = param(
        1.0, "contact_point sampled: weight of the sampled finger point's (tangential) distance "
        "to the synthesized contact against the touching point's (1 = equal)", ge=0)

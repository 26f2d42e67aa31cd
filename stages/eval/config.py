"""Configuration of ``fgs eval`` (the ``eval`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class EvalConfig:
    """The paper's experiments (docs/CONVENTIONS.md §8). ``--runs N`` overrides every ``*runs`` count."""

    runs: int = param(100, "runs per object and fingertip size in the table, noisy and partial experiments (paper: 100)", ge=1, le=100_000)
    objects: tuple[str, ...] = param(("bunny", "plane", "waschmittel", "cup", "spoon", "milk_box"), "objects of the table experiment")
    sizes: tuple[str, ...] = param(("r1", "r2"), "fingertip sizes of the table experiment (keys of `fingertips`)")
    tolerance_objects: tuple[str, ...] = param(("bunny", "plane", "waschmittel"), "objects of the tolerance, noisy and partial experiments")
    tolerance_grasps: int = param(100, "synthesized stable grasps per object in the tolerance experiment (paper: 100)", ge=1, le=100_000)
    tolerance_perturbations: int = param(20, "perturbed copies per synthesized grasp and error range", ge=1, le=10_000)
    tolerance_ranges: tuple[float, ...] = param((1.0, 2.0), "positioning-error ranges, in fingertip sizes r (paper: 1 and 2)", gt=0)
    fingertip: str = param("r1", "fingertip size of the tolerance, noisy, partial, curves and ablation experiments (paper: r1)")
    partial_views: int = param(1, "partial experiment: views per run at most; a run that finds no grasp on its first k views plans again with view k+1 (`fgs eval partial --views N`)", ge=1, le=12)
    partial_rounds: int = param(30, "partial experiment: rounds a run spends on one view's cloud (and on each added view's) before it counts as finding no grasp there; plan.max_rounds bounds the other experiments", ge=1, le=10_000)
    observed_distance: float = param(0.003, "a realized contact within this distance of an observed (scanned) point lies on the observed surface, m", gt=0)
    curves_object: str = param("bunny", "object of the curves experiment (paper: bunny)")
    ablation_objects: tuple[str, ...] = param(("bunny", "plane", "waschmittel"), "objects of the ablation")
    ablation_methods: tuple[str, ...] = param(("multilevel", "flat", "random"), "search methods compared by the ablation (plan.method values)")
    ablation_variants: tuple[str, ...] = param(("paper/code", "paper/fit", "complete/code", "complete/fit"), "hand-model variants compared by the ablation with the multilevel search, each 'reach.code/plan.final_check': the paper's 6-number code or the complete one, the rigidly aligned nearest sample or the kinematic fit")
    ablation_runs: int = param(30, "runs per object and method in the ablation", ge=1, le=100_000)
    cache: bool = param(True, "reuse fresh upstream artifacts (artifacts/<object>/<size>/, DIR/cache/) and write new ones to DIR/cache/")

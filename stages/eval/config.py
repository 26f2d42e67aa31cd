"""Configuration of ``fgs eval`` (the ``eval`` section of pipeline.yaml)."""

from __future__ import annotations

from dataclasses import dataclass

from fgs.configtypes import param


@dataclass(frozen=True)
class EvalConfig:
    """The paper's experiments (SPEC.md §8)."""

    runs: int = param(100, "runs per object and fingertip size", ge=1)
    objects: tuple[str, ...] = param(("bunny", "plane", "waschmittel", "cup", "spoon", "milk_box"), "objects of the table experiment")
    tolerance_objects: tuple[str, ...] = param(("bunny", "plane", "waschmittel"), "objects of the tolerance, noisy and partial experiments")
    tolerance_perturbations: int = param(20, "perturbed copies per synthesized grasp in the tolerance experiment", ge=1)

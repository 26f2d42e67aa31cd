"""fgs.realize: planned grasps executed with the hand in pybullet (docs/CONVENTIONS.md §7, docs/realize.md).

``fgs.realize.sim`` is the only pybullet importer; ``fgs.realize.core`` holds the steps
(align, open, close with the Barrett coupling and TorqueSwitch, descent) against a duck-typed
world; ``fgs.realize.pipeline`` runs them over a plans artifact.
"""

"""fgs: hierarchical fingertip space for multi-fingered precision grasping.

The package's source lives in ``stages/`` and imports as ``fgs``. Each stage
(extract, hierarchy, reach, plan, realize, eval) has a pure numpy core, one artifact module in
``fgs.artifacts`` and a thin click command.
"""

__version__ = "0.1.0"

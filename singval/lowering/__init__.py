"""Lowering: singval atoms → epigraph variables + batched LMIs with the anchors' current values.

The layer below both the re-anchoring loop (:mod:`singval.iterate`) and the solver backends
(:mod:`singval.solvers`): it knows the atoms, not the loop, the backends or meshes.
"""

from singval.lowering.rewrite import AnchorMode, Expansion, Rewriter, problem_anchors

__all__ = ["Rewriter", "AnchorMode", "Expansion", "problem_anchors"]

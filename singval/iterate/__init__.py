"""The re-anchoring loop: rewrite, solve, re-anchor, repeat."""

from singval.iterate.loop import solve
from singval.iterate.result import AtomCertificate, IterationRecord, Result
from singval.lowering.rewrite import Rewriter, problem_anchors

__all__ = ["solve", "Result", "IterationRecord", "AtomCertificate", "Rewriter", "problem_anchors"]

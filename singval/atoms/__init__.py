"""Singular-value atoms for CVXPY: ``sigma_max``, ``sigma_min`` and their ``Anchor``."""

from singval.atoms.anchor import Anchor
from singval.atoms.canon import register_canonicalizers
from singval.atoms.sigma_max import SigmaMax, sigma_max
from singval.atoms.sigma_min import SigmaMin, anchored_minorant, sigma_min

register_canonicalizers()

__all__ = ["Anchor", "SigmaMax", "SigmaMin", "sigma_max", "sigma_min", "anchored_minorant"]

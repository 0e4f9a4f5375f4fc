"""Certification of results by numpy SVD (independent of any solver's claims)."""

from singval.metrics.certify import Certificate, certify, singular_values

__all__ = ["Certificate", "certify", "singular_values"]

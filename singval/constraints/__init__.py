"""The paper's constraints (§6.1) on a :class:`~singval.maps.SimplicialMap`: bi, bsi, bcd, eqc, positions."""

from singval.constraints.distortion import bcd, bi, bsi, eqc, fix_coordinates, positions

CONSTRAINTS = {"bi": bi, "bsi": bsi, "bcd": bcd}

__all__ = ["bi", "bsi", "bcd", "eqc", "positions", "fix_coordinates", "CONSTRAINTS"]

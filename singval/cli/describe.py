"""One line describing a validated run config (mesh, handles, energy, constraints), for the CLI's messages."""

from __future__ import annotations

from typing import Any

__all__ = ["describe"]


def describe(cfg: Any) -> str:
    """``", mesh ..., 2 handle(s), energy arap, constraints bcd(2)"`` (empty when the config has none of them)."""
    parts = []
    mesh = getattr(cfg, "mesh", None)
    if mesh is not None:
        parts.append(f"mesh {mesh.generate} {mesh.counts}" if mesh.generate else f"mesh {mesh.file}")
    handles = getattr(cfg, "handles", None)
    if handles is not None:
        parts.append(f"{len(handles)} handle(s)")
    if getattr(cfg, "energy", None):
        parts.append(f"energy {cfg.energy}")
    cons = getattr(cfg, "constraints", None)
    if cons:
        parts.append("constraints " + ", ".join(f"{c.type}({c.k:g})" for c in cons))
    return (", " + ", ".join(parts)) if parts else ""

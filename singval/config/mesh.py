"""The rest mesh and its handles: the keys the mesh applications (deformation, quasiconformal) share."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from singval.config.common import Count, Finite, RunConfigBase
from singval.config.common import Strict as _Strict
from singval.options.mesh_apps import DEFORMATION, Init

__all__ = ["GENERATORS", "BoxSpec", "HandleSpec", "JitterSpec", "MeshAppConfig", "MeshSpec", "TransformSpec"]

#: Mesh generators and their dimension.
GENERATORS = {"bar": 3, "cube": 3, "rectangle": 2, "square": 2}


class MeshSpec(_Strict):
    """Rest mesh: generated (``generate`` + ``counts`` [+ ``extent``]) or read from ``file``."""

    generate: Literal["bar", "cube", "rectangle", "square"] | None = None
    counts: list[Count] | None = None
    extent: list[list[Finite]] | None = None
    file: str | None = None
    orient: bool = False

    @field_validator("file")
    @classmethod
    def _resolve_file(cls, v: str | None, info: ValidationInfo) -> str | None:
        if v is None:
            return v
        base = Path((info.context or {}).get("base_dir", "."))
        p = Path(v).expanduser()
        p = p if p.is_absolute() else (base / p)
        p = p.resolve()
        if not p.is_file():
            where = ("" if Path(v).is_absolute()
                     else f" (relative paths are relative to the config's folder {base.resolve()})")
            raise ValueError(f"no such mesh file {p}{where}; fix the path")
        return str(p)

    @model_validator(mode="after")
    def _one_source(self) -> MeshSpec:
        if (self.generate is None) == (self.file is None):
            raise ValueError("give exactly one of 'generate' (bar, cube, rectangle, square) or 'file'")
        if self.file is not None:
            if self.counts is not None or self.extent is not None:
                raise ValueError("'counts' and 'extent' only apply to 'generate', not to 'file'")
            return self
        assert self.generate is not None  # exactly one of generate and file (checked above)
        d = GENERATORS[self.generate]
        if self.counts is None:
            raise ValueError(f"'generate: {self.generate}' needs 'counts' ({d} vertex counts, each >= 2)")
        if len(self.counts) != d:
            raise ValueError(f"'counts' needs {d} entries for {self.generate} (a {d}D mesh); got {len(self.counts)}")
        if self.generate in ("cube", "square") and len(set(self.counts)) != 1:
            other = "bar" if d == 3 else "rectangle"
            raise ValueError(f"{self.generate} needs equal counts; got {self.counts} (use '{other}' for unequal ones)")
        if self.extent is not None:
            if len(self.extent) != 2 or any(len(c) != d for c in self.extent):
                raise ValueError(f"'extent' must be [[min corner], [max corner]] with {d} numbers each")
            if any(hi <= lo for lo, hi in zip(*self.extent, strict=True)):
                raise ValueError(f"'extent' max corner {self.extent[1]} must exceed min corner {self.extent[0]} on "
                                 "every axis")
        return self

    @property
    def dim(self) -> int | None:
        """Spatial dimension of a generated mesh (None for a file: known only after loading)."""
        return GENERATORS[self.generate] if self.generate else None


class BoxSpec(_Strict):
    """Axis-aligned box in rest coordinates, inclusive; ``null`` entries are unbounded."""

    min: list[Finite | None] | None = None
    max: list[Finite | None] | None = None


class JitterSpec(_Strict):
    """Seeded Gaussian noise ``N(0, sigma^2)`` added to each target coordinate."""

    sigma: Annotated[float, Field(ge=0, allow_inf_nan=False)]
    seed: int = 0


_Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


class TransformSpec(_Strict):
    """Targets ``R (p - center) + center + translate (+ jitter)`` of the selected rest positions ``p``.

    ``rotate`` is a list of ``[axis, degrees]`` steps applied in order (axis ``x``, ``y``, ``z`` or a
    3-vector; ignored in 2D), or ``matrix`` a rotation matrix; ``center`` defaults to the centroid
    of the selected vertices.
    """

    rotate: list[tuple[Literal["x", "y", "z"] | _Vec3, Finite]] | None = None
    matrix: list[list[Finite]] | None = None
    center: list[Finite] | None = None
    translate: list[Finite] | None = None
    jitter: JitterSpec | None = None

    @model_validator(mode="after")
    def _rotation(self) -> TransformSpec:
        if self.rotate is not None and self.matrix is not None:
            raise ValueError("give at most one of 'rotate' and 'matrix'")
        if self.matrix is not None:
            d = len(self.matrix)
            if d not in (2, 3) or any(len(r) != d for r in self.matrix):
                raise ValueError("'matrix' must be a 2x2 or 3x3 list of rows")
        return self


class HandleSpec(_Strict):
    """Vertices held at targets: select by ``box``, ``vertices`` (indices) or ``corners: true``."""

    name: str | None = None
    box: BoxSpec | None = None
    vertices: list[Annotated[int, Field(ge=0)]] | None = None
    corners: bool = False
    transform: TransformSpec | None = None

    @model_validator(mode="after")
    def _one_selector(self) -> HandleSpec:
        given = [k for k, on in (("box", self.box is not None), ("vertices", self.vertices is not None),
                                 ("corners", self.corners)) if on]
        if len(given) != 1:
            raise ValueError("a handle needs exactly one of 'box', 'vertices' or 'corners: true'"
                             + (f"; got {', '.join(given)}" if given else ""))
        if self.vertices is not None and not self.vertices:
            raise ValueError("'vertices' is empty; list at least one vertex index")
        return self

    def dims_used(self) -> dict[str, int]:
        """Lengths of the coordinate lists in this handle (key path -> length), to check against d."""
        out: dict[str, int] = {}
        if self.box is not None:
            for k in ("min", "max"):
                v = getattr(self.box, k)
                if v is not None:
                    out[f"box.{k}"] = len(v)
        t = self.transform
        if t is not None:
            for k in ("center", "translate", "matrix"):
                v = getattr(t, k)
                if v is not None:
                    out[f"transform.{k}"] = len(v)
        return out


class MeshAppConfig(RunConfigBase):
    """Applications on a rest mesh with handles."""

    mesh: MeshSpec
    handles: list[HandleSpec] = Field(default_factory=list)
    init: Init = Field(DEFORMATION.init, description="Starting map: rest, aaap or arap.")

    @model_validator(mode="after")
    def _handle_dims(self) -> MeshAppConfig:
        d = self.mesh.dim
        if d is None:
            return self
        for i, h in enumerate(self.handles):
            for key, n in h.dims_used().items():
                if n != d:
                    raise ValueError(f"handles.{i}.{key} has {n} entries but the mesh is {d}D")
        return self

"""Pydantic models of singval's YAML run files: one model per application, a discriminated union on ``app:``.

The models describe *what* to run (mesh, handles, energy, bounds, solver settings); they do
not compute anything. Adding an application means adding a model here (deriving from
:class:`RunConfigBase` or :class:`MeshAppConfig`, with ``app: Literal["<name>"]``), listing it in
:data:`APP_MODELS`, and registering a runner in :mod:`singval.runs.apps`.

Paths (``mesh.file``) are resolved against the folder of the config file, which is passed as
validation context ``{"base_dir": ...}`` by :func:`singval.config.load_config`.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

__all__ = [
    "APP_MODELS",
    "CONSTRAINT_NAMES",
    "ENERGY_NAMES",
    "GENERATORS",
    "AppConfig",
    "BoxSpec",
    "CertifySpec",
    "ConstraintSpec",
    "DeformationConfig",
    "DeformationLoopSpec",
    "HandleSpec",
    "JitterSpec",
    "LoopSpec",
    "MeshAppConfig",
    "MeshSpec",
    "QuasiconformalConfig",
    "RunConfigBase",
    "SolverSpec",
    "TransformSpec",
]

#: Energies of :func:`singval.apps.deformation.deform` (kept in sync by a test).
ENERGY_NAMES = ("arap", "aaap", "dirichlet", "lscm", "l1cm")
#: Constraint types of :func:`singval.apps.deformation.deform` (kept in sync by a test).
CONSTRAINT_NAMES = ("bi", "bsi", "bcd")
#: Mesh generators and their dimension.
GENERATORS = {"bar": 3, "cube": 3, "rectangle": 2, "square": 2}

Energy = Literal["arap", "aaap", "dirichlet", "lscm", "l1cm"]
ConstraintType = Literal["bi", "bsi", "bcd"]
Init = Literal["rest", "aaap", "arap"]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Count = Annotated[int, Field(ge=2)]
Bound = Annotated[float, Field(ge=1, allow_inf_nan=False)]
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class _Strict(BaseModel):
    """Every model rejects unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True)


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
            where = "" if Path(v).is_absolute() else f" (relative paths are relative to the config's folder {base.resolve()})"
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
            if any(hi <= lo for lo, hi in zip(*self.extent)):
                raise ValueError(f"'extent' max corner {self.extent[1]} must exceed min corner {self.extent[0]} on every axis")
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


class TransformSpec(_Strict):
    """Targets ``R (p - center) + center + translate (+ jitter)`` of the selected rest positions ``p``.

    ``rotate`` is a list of ``[axis, degrees]`` steps applied in order (axis ``x``, ``y``, ``z`` or a
    3-vector; ignored in 2D), or ``matrix`` a rotation matrix; ``center`` defaults to the centroid
    of the selected vertices.
    """

    rotate: list[tuple[Literal["x", "y", "z"] | Annotated[list[Finite], Field(min_length=3, max_length=3)], Finite]] | None = None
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


class ConstraintSpec(_Strict):
    """A singular-value constraint: ``bi`` (bounded isometric), ``bsi`` (up to global scale), ``bcd``
    (bounded conformal distortion), each with a bound ``k >= 1``."""

    type: ConstraintType
    k: Bound


class SolverSpec(_Strict):
    """Solver backend (``null``: singval's default by problem size), tolerance preset, extra options."""

    name: str | None = None
    tolerance: Literal["low", "default", "high"] = "default"
    options: dict[str, Any] = Field(default_factory=dict)


class LoopSpec(_Strict):
    """Re-anchoring loop limits: ``max_iters`` solves, stop when the objective decreases by <= ``tol``
    (relative; null: matched to the solver)."""

    max_iters: Annotated[int, Field(ge=1)] = 50
    tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None


class DeformationLoopSpec(LoopSpec):
    """Loop limits plus when to run phase-I (slack repair of infeasible first anchors)."""

    phase1: Literal["auto", "always", "never"] = "auto"


class EqcLoopSpec(LoopSpec):
    """Loop limits of each ``k`` step of the extremal quasiconformal app."""

    max_iters: Annotated[int, Field(ge=1)] = 30


class CertifySpec(_Strict):
    """Relative tolerance of the SVD certificate."""

    rtol: Annotated[float, Field(gt=0, lt=1)] = 1e-4


class RunConfigBase(_Strict):
    """Keys every application accepts."""

    app: str
    name: str | None = None
    description: str | None = None
    solver: SolverSpec = Field(default_factory=SolverSpec)
    certify: CertifySpec = Field(default_factory=CertifySpec)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str | None) -> str | None:
        if v is not None and not _NAME_RE.match(v):
            raise ValueError(f"{v!r} is not a valid run name: use letters, digits, '.', '_', '-' (it names the output folder)")
        return v


class MeshAppConfig(RunConfigBase):
    """Applications on a rest mesh with handles."""

    mesh: MeshSpec
    handles: list[HandleSpec] = Field(default_factory=list)
    init: Init = "rest"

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


class DeformationConfig(MeshAppConfig):
    """Bounded-distortion deformation (paper §6.1, Figure 2)."""

    app: Literal["deformation"]
    energy: Energy = "arap"
    constraints: list[ConstraintSpec] = Field(default_factory=list)
    loop: DeformationLoopSpec = Field(default_factory=DeformationLoopSpec)


class QuasiconformalConfig(MeshAppConfig):
    """Extremal quasiconformal map (paper eq. 15, Figures 1 and 4)."""

    app: Literal["quasiconformal"]
    k0: Bound = 50.0
    k_tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-2
    max_outer: Annotated[int, Field(ge=1)] = 30
    energy_budget: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 10.0
    early_reset: bool = True
    loop: EqcLoopSpec = Field(default_factory=EqcLoopSpec)


#: Every application model; the union below discriminates on ``app``.
APP_MODELS: tuple[type[RunConfigBase], ...] = (DeformationConfig, QuasiconformalConfig)

AppConfig = Annotated[Union[DeformationConfig, QuasiconformalConfig], Field(discriminator="app")]  # noqa: UP007

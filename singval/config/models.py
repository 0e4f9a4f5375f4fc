"""Pydantic models of singval's YAML run files: one model per application, a discriminated union on ``app:``.

The models describe *what* to run (mesh, handles, energy, bounds, solver settings); they do
not compute anything. Adding an application means adding a model here (deriving from
:class:`RunConfigBase` or :class:`MeshAppConfig`, with ``app: Literal["<name>"]``), listing it in
:data:`APP_MODELS`, and registering a runner in :mod:`singval.runs.apps`.

Paths (``mesh.file``; ``surface``, ``source`` and ``target`` when they are not sample names) are resolved
against the folder of the config file, which is passed as
validation context ``{"base_dir": ...}`` by :func:`singval.config.load_config`.
"""

from __future__ import annotations

import difflib
import itertools
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

__all__ = [
    "APP_MODELS",
    "CONSTRAINT_NAMES",
    "ENERGY_NAMES",
    "GENERATORS",
    "ICP_DEFORMATIONS",
    "ICP_METHODS",
    "ICP_SOURCES",
    "PARAM_SAMPLES",
    "QUAT_NORM_TOL",
    "ROTATION_MATRIX_TOL",
    "AppConfig",
    "BoxSpec",
    "CertifySpec",
    "ConstraintSpec",
    "DeformationConfig",
    "DeformationLoopSpec",
    "EulerSpec",
    "HandleSpec",
    "IcpCorrespondenceSpec",
    "IcpDeformationSpec",
    "IcpEnclosingSpec",
    "JitterSpec",
    "KarcherMeanConfig",
    "LoopSpec",
    "MeshAppConfig",
    "MeshSpec",
    "NonrigidIcpConfig",
    "ParamLoopSpec",
    "ParameterizationConfig",
    "QuasiconformalConfig",
    "RotationAppConfig",
    "RotationCertifySpec",
    "RotationExploreConfig",
    "RotationGeodesicConfig",
    "RotationLoopSpec",
    "RotationPairSpec",
    "RotationSpec",
    "RunConfigBase",
    "SolverSpec",
    "TetWildSpec",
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


# --------------------------------------------------------------------------------------------- rotations
# The rotation apps (paper §6.3). Rotations are written in one of scipy's ``Rotation.from_*`` forms and
# checked here in plain Python (this layer does no numerics); the runner turns them into matrices.

#: A quaternion is accepted when ``| ||q|| - 1 | <= QUAT_NORM_TOL`` and then normalised (so quaternions
#: written with 3-4 decimals work); beyond that it is an error unless the spec says ``normalize: true``.
QUAT_NORM_TOL = 1e-3
#: A matrix is accepted when ``max |RᵀR - I| <= ROTATION_MATRIX_TOL`` and ``|det R - 1| <= ROTATION_MATRIX_TOL``
#: (the rotation apps' own test, ``singval.apps.rotations.ROTATION_ATOL``).
ROTATION_MATRIX_TOL = 1e-6
_ROTATION_FORMS = ("axis_angle", "rotvec", "quat", "matrix", "euler", "mrp")
_EULER_SEQ = re.compile(r"^(?:[xyz]{1,3}|[XYZ]{1,3})$")
_FORMS_HELP = ("identity, or a mapping with one of axis_angle: [ax, ay, az, degrees], rotvec: [..] + degrees: "
               "true|false, quat: [x, y, z, w] (scalar last), matrix: [[..], [..], [..]], "
               "euler: {seq, angles, degrees}, mrp: [..]")
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


def _det3(m: list[list[float]]) -> float:
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


def _from_python_rotation(v: Any) -> Any:
    """A scipy ``Rotation`` (single) -> ``{quat: ...}``, a (3, 3) array -> ``{matrix: ...}``; else unchanged."""
    as_quat = getattr(v, "as_quat", None)
    if callable(as_quat) and not isinstance(v, dict):
        if not getattr(v, "single", True):
            raise ValueError(f"give one rotation here, not a stack of {len(v)}")
        return {"quat": [float(x) for x in as_quat()]}
    shape = getattr(v, "shape", None)
    if shape is not None and hasattr(v, "tolist") and not isinstance(v, dict):
        if tuple(shape) != (3, 3):
            raise ValueError(f"an array given as a rotation must be a 3x3 matrix; got shape {tuple(shape)}")
        return {"matrix": v.tolist()}
    return v


def _rotation_list(v: Any) -> Any:
    """A scipy ``Rotation`` stack or a (k, 3, 3) array -> a list of specs (for ``rotations`` / ``corners``)."""
    as_quat = getattr(v, "as_quat", None)
    if callable(as_quat) and not isinstance(v, (dict, list)):
        q = as_quat()
        return [{"quat": [float(x) for x in row]} for row in (q.reshape(-1, 4) if hasattr(q, "reshape") else q)]
    shape = getattr(v, "shape", None)
    if shape is not None and hasattr(v, "tolist") and len(shape) == 3 and tuple(shape[1:]) == (3, 3):
        return [{"matrix": m} for m in v.tolist()]
    return v


class EulerSpec(_Strict):
    """Euler angles, read as ``scipy.spatial.transform.Rotation.from_euler(seq, angles, degrees=degrees)``.

    ``seq``: 1 to 3 axes, all lowercase ``x y z`` (extrinsic: about the fixed axes) or all uppercase
    ``X Y Z`` (intrinsic: about the rotating axes), no axis twice in a row. ``angles``: one per axis.
    ``degrees``: required, so the unit is never guessed.
    """

    seq: str
    angles: list[Finite]
    degrees: bool

    @field_validator("angles", mode="before")
    @classmethod
    def _scalar_angle(cls, v: Any) -> Any:
        return [v] if isinstance(v, (int, float)) and not isinstance(v, bool) else v

    @field_validator("seq")
    @classmethod
    def _seq(cls, v: str) -> str:
        if not _EULER_SEQ.match(v):
            raise ValueError(f"{v!r} is not an Euler sequence: use 1-3 of x, y, z (extrinsic) or of X, Y, Z "
                             "(intrinsic), not mixed, e.g. xyz or ZYX")
        if any(a == b for a, b in itertools.pairwise(v)):
            raise ValueError(f"{v!r}: consecutive axes must differ (scipy's rule), e.g. xyx or xyz")
        return v

    @model_validator(mode="after")
    def _one_angle_per_axis(self) -> EulerSpec:
        if len(self.angles) != len(self.seq):
            raise ValueError(f"'angles' needs {len(self.seq)} value(s), one per axis of seq {self.seq!r}; "
                             f"got {len(self.angles)}")
        return self


class RotationSpec(_Strict):
    """One rotation in SO(3), in exactly one of scipy's ``Rotation.from_*`` forms.

    * ``identity`` (the bare word instead of a mapping).
    * ``axis_angle: [ax, ay, az, angle]``: a non-zero axis (normalised) and the angle **in degrees**,
      right-handed about the axis.
    * ``rotvec: [vx, vy, vz]`` with ``degrees: true|false`` (required): axis times angle, as
      ``Rotation.from_rotvec(v, degrees=...)``.
    * ``quat: [x, y, z, w]``: **scalar last**, scipy's convention (``Rotation.from_quat``);
      ``scalar_first: true`` reads ``[w, x, y, z]`` instead. A quaternion whose norm is within
      :data:`QUAT_NORM_TOL` of 1 is accepted and stored normalised; any other norm is an error unless
      ``normalize: true`` (then every non-zero quaternion is normalised, as scipy does). ``q`` and ``-q``
      are the same rotation.
    * ``matrix: [[r00, r01, r02], [r10, ...], [r20, ...]]``: rows of a rotation matrix, orthogonal with
      det +1 within :data:`ROTATION_MATRIX_TOL` (it acts on column vectors: ``x' = R x``).
    * ``euler: {seq: xyz, angles: [a, b, c], degrees: true}``: :class:`EulerSpec`.
    * ``mrp: [p1, p2, p3]``: modified Rodrigues parameters (``Rotation.from_mrp``).

    From Python, a single :class:`scipy.spatial.transform.Rotation` (stored as its quaternion) or a
    (3, 3) array (stored as ``matrix``) is accepted too.
    """

    # flags first: the form validators below read them
    degrees: bool | None = None
    scalar_first: bool = False
    normalize: bool = False
    axis_angle: Annotated[list[Finite], Field(min_length=4, max_length=4)] | None = None
    rotvec: Vec3 | None = None
    quat: Annotated[list[Finite], Field(min_length=4, max_length=4)] | None = None
    matrix: list[list[Finite]] | None = None
    euler: EulerSpec | None = None
    mrp: Vec3 | None = None

    @model_validator(mode="before")
    @classmethod
    def _shorthands(cls, v: Any) -> Any:
        if isinstance(v, str):
            if v.strip().lower() == "identity":
                return {"quat": [0.0, 0.0, 0.0, 1.0]}
            raise ValueError(f"{v!r} is not a rotation; write {_FORMS_HELP}")
        v = _from_python_rotation(v)
        if isinstance(v, (list, tuple)):  # pydantic reports ValueError (not TypeError) with the key's line
            raise ValueError(f"a bare list is not a rotation (which form?); write {_FORMS_HELP}")  # noqa: TRY004
        return v

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> dict[str, Any]:
        # the JSON Schema also accepts the bare word ``identity`` (``_shorthands`` above)
        return {"anyOf": [{"const": "identity", "type": "string"}, handler(core_schema)]}

    @field_validator("axis_angle")
    @classmethod
    def _axis(cls, v: list[float] | None) -> list[float] | None:
        if v is not None and math.sqrt(sum(x * x for x in v[:3])) < 1e-12:
            raise ValueError(f"the axis {v[:3]} is zero; give a non-zero axis, e.g. [0, 0, 1, {v[3]:g}]")
        return v

    @field_validator("quat")
    @classmethod
    def _unit(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if v is None:
            return v
        norm = math.sqrt(sum(x * x for x in v))
        if norm < 1e-12:
            raise ValueError("the zero quaternion is not a rotation")
        if abs(norm - 1.0) > QUAT_NORM_TOL and not info.data.get("normalize", False):
            raise ValueError(f"not a unit quaternion: norm {norm:.6g} is more than {QUAT_NORM_TOL:g} from 1; fix "
                             "it, or add 'normalize: true' to divide it by its norm")
        return [x / norm for x in v]

    @field_validator("matrix")
    @classmethod
    def _rotation_matrix(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is None:
            return v
        if len(v) != 3 or any(len(r) != 3 for r in v):
            raise ValueError(f"'matrix' must be 3 rows of 3 numbers; got {len(v)} row(s) of "
                             f"{sorted({len(r) for r in v})} number(s)")
        orth = max(abs(sum(v[k][i] * v[k][j] for k in range(3)) - (1.0 if i == j else 0.0))
                   for i in range(3) for j in range(3))
        det = _det3(v)
        if det < 0:
            raise ValueError(f"det = {det:.6g} < 0: a reflection, not a rotation; flip the sign of one row or "
                             "column")
        if orth > ROTATION_MATRIX_TOL or abs(det - 1.0) > ROTATION_MATRIX_TOL:
            raise ValueError(f"not a rotation matrix: max|RᵀR - I| = {orth:.3g}, det = {det:.9g} (need both within "
                             f"{ROTATION_MATRIX_TOL:g}); give more digits, or use quat / axis_angle / euler")
        return v

    @model_validator(mode="after")
    def _one_form(self) -> RotationSpec:
        given = [k for k in _ROTATION_FORMS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of " + ", ".join(_ROTATION_FORMS)
                             + (f"; got {', '.join(given)}" if given else f" (or identity): {_FORMS_HELP}"))
        form = given[0]
        if form == "rotvec" and self.degrees is None:
            raise ValueError("'rotvec' needs 'degrees: true' (angle in degrees) or 'degrees: false' (radians)")
        if form != "rotvec" and self.degrees is not None:
            where = " (put it inside euler: {...})" if form == "euler" else ""
            raise ValueError(f"'degrees' only applies to rotvec{where}; axis_angle is always in degrees")
        for flag in ("scalar_first", "normalize"):
            if getattr(self, flag) and form != "quat":
                raise ValueError(f"'{flag}' only applies to quat")
        return self

    @model_serializer(mode="wrap")
    def _compact(self, handler: SerializerFunctionWrapHandler) -> dict:
        data = handler(self)
        return {k: v for k, v in data.items()
                if v is not None and not (k in ("scalar_first", "normalize") and v is False)}

    @property
    def form(self) -> str:
        """Which form was given: ``axis_angle``, ``rotvec``, ``quat``, ``matrix``, ``euler`` or ``mrp``."""
        return next(k for k in _ROTATION_FORMS if getattr(self, k) is not None)


class _AliasStrict(_Strict):
    """Strict, with ``from`` (a Python keyword) accepted and written as ``from`` (field ``from_``)."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_by_name=True, validate_by_alias=True,
                              serialize_by_alias=True)


class RotationPairSpec(_AliasStrict):
    """The two ends of one geodesic."""

    from_: RotationSpec = Field(alias="from")
    to: RotationSpec


class RotationLoopSpec(_Strict):
    """Re-anchoring loop limits of the rotation apps. ``null`` keeps the apps' per-solver defaults:
    Clarabel and other interior-point solvers stop when no matrix moves by more than ``step_tol = 1e-6``
    (``tol = 1e-13``); SCS uses singval's own ``tol`` (``singval.solvers.presets``)."""

    max_iters: Annotated[int, Field(ge=1)] = 100
    tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    step_tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None


class RotationCertifySpec(CertifySpec):
    """What a rotation run must show to be ``certified`` (checked from numpy SVD and scipy, not the solver).

    ``rtol``: the solver's raw matrices satisfy the constraint ``σmin >= 1 - rtol`` (all apps).
    ``angle_tol_deg``: rotation_geodesic: max angle between the path and scipy's Slerp;
    rotation_explore: max angle of our grid's borders off the geodesic between their corners.
    ``sigma_tol``: karcher_mean, rotation_explore: the raw solution of (22) is a rotation,
    ``max |σ - 1| <= sigma_tol``. ``orthogonality_tol``: the saved rotations, ``max |RᵀR - I|`` and
    ``|det R - 1|``.
    """

    angle_tol_deg: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-3
    sigma_tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-3
    orthogonality_tol: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-6


class RotationAppConfig(RunConfigBase):
    """Keys of the rotation applications (paper §6.3): solver, loop, certification tolerances."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_by_name=True, validate_by_alias=True,
                              serialize_by_alias=True)

    loop: RotationLoopSpec = Field(default_factory=RotationLoopSpec)
    certify: RotationCertifySpec = Field(default_factory=RotationCertifySpec)


class RotationGeodesicConfig(RotationAppConfig):
    """Discrete geodesic(s) between rotations (paper eq. 21): ``from`` -> ``to`` in ``n_segments`` steps.

    ``pairs`` adds more paths (a batch, solved jointly by default; ``batch: loop`` solves them one by
    one); with ``pairs`` the top-level ``from``/``to`` may be left out. Paths are ordered ``from``/``to``
    first, then ``pairs`` in order.
    """

    app: Literal["rotation_geodesic"]
    from_: RotationSpec | None = Field(default=None, alias="from")
    to: RotationSpec | None = None
    pairs: list[RotationPairSpec] = Field(default_factory=list)
    n_segments: Annotated[int, Field(ge=1)] = 8
    batch: Literal["auto", "joint", "loop"] = "auto"

    @model_validator(mode="after")
    def _some_path(self) -> RotationGeodesicConfig:
        if (self.from_ is None) != (self.to is None):
            missing = "to" if self.to is None else "from"
            raise ValueError(f"'{missing}' is missing: give both 'from' and 'to' (or neither, with 'pairs')")
        if self.from_ is None and not self.pairs:
            raise ValueError("no path: give 'from' and 'to', and/or 'pairs: [{from: ..., to: ...}, ...]'")
        return self

    def endpoints(self) -> list[tuple[str, RotationSpec, RotationSpec]]:
        """``(key, from, to)`` per path in order; ``key`` is ``""`` or ``"pairs.<i>."`` (for messages)."""
        out = [("", self.from_, self.to)] if self.from_ is not None else []
        return out + [(f"pairs.{i}.", p.from_, p.to) for i, p in enumerate(self.pairs)]


class KarcherMeanConfig(RotationAppConfig):
    """Weighted Karcher mean of rotations (paper eq. 22): chains of ``n_links`` segments to a shared end."""

    app: Literal["karcher_mean"]
    rotations: Annotated[list[RotationSpec], Field(min_length=1)]
    weights: list[Annotated[float, Field(ge=0, allow_inf_nan=False)]] | None = None
    n_links: Annotated[int, Field(ge=1)] = 5

    @field_validator("rotations", mode="before")
    @classmethod
    def _stack(cls, v: Any) -> Any:
        return _rotation_list(v)

    @field_validator("weights")
    @classmethod
    def _weights(cls, v: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if v is None:
            return v
        rot = info.data.get("rotations")
        if rot is not None and len(v) != len(rot):
            raise ValueError(f"needs one weight per rotation: {len(rot)}; got {len(v)}")
        if sum(v) <= 0:
            raise ValueError("the weights sum to 0; give at least one positive weight")
        return v


class RotationExploreConfig(RotationAppConfig):
    """The Figure 11 grid: bilinearly weighted Karcher means of four corners, next to Alexa's log-exp average."""

    app: Literal["rotation_explore"]
    corners: list[RotationSpec]
    shape: Annotated[list[Annotated[int, Field(ge=2)]], Field(min_length=2, max_length=2)] = Field(
        default_factory=lambda: [5, 5])
    n_links: Annotated[int, Field(ge=1)] = 4
    warm_start: bool = True

    @field_validator("corners", mode="before")
    @classmethod
    def _stack(cls, v: Any) -> Any:
        return _rotation_list(v)

    @field_validator("corners")
    @classmethod
    def _four(cls, v: list[RotationSpec]) -> list[RotationSpec]:
        if len(v) != 4:
            raise ValueError(f"needs exactly 4 rotations, in the order top-left, top-right, bottom-left, "
                             f"bottom-right; got {len(v)}")
        return v


# ------------------------------------------------------------------------------- surface applications
# Volumetric parameterisation onto a cube (paper §6.1) and non-rigid ICP (§6.2). Their inputs are closed
# triangle surfaces: a named sample shipped inside an installed wheel, or a surface file. The sample names
# are repeated here (this layer imports no numerics) and kept in sync with the apps by a test.

#: Named samples of :func:`singval.apps.parameterization.parameterize` (``parameterization.SAMPLES``).
PARAM_SAMPLES = ("airplane", "bone", "bunny", "cow", "sphere")
#: Named sources of the non-rigid ICP pairs (``nonrigid_icp.pairs.SOURCES``).
ICP_SOURCES = ("bone", "bunny", "cow", "sphere")
#: Synthetic deformations of the non-rigid ICP pairs (``nonrigid_icp.pairs.DEFORMATIONS``).
ICP_DEFORMATIONS = ("bend", "twist", "random")
#: Methods of :func:`singval.apps.nonrigid_icp.register_surfaces` (``nonrigid_icp.METHODS``).
ICP_METHODS = ("bsi", "baseline", "amberg")
_SURFACE_SUFFIXES = ".obj, .off, .ply, .stl"
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]


def _surface_ref(v: str, info: ValidationInfo, samples: tuple[str, ...]) -> str:
    """A named sample (kept as written) or a surface file (resolved against the config's folder)."""
    if v in samples:
        return v
    base = Path((info.context or {}).get("base_dir", "."))
    raw = Path(v).expanduser()
    p = (raw if raw.is_absolute() else base / raw).resolve()
    if p.is_file():
        return str(p)
    if not raw.suffix and len(raw.parts) == 1:  # a bare word: meant as a sample name
        close = difflib.get_close_matches(v, samples, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown sample mesh {v!r}{hint}; use one of {', '.join(samples)}, or the path of a "
                         f"surface file ({_SURFACE_SUFFIXES})")
    where = "" if raw.is_absolute() else f" (relative paths are relative to the config's folder {base.resolve()})"
    raise ValueError(f"no such surface file {p}{where}; fix the path, or use a sample: {', '.join(samples)}")


class TetWildSpec(_Strict):
    """More fTetWild options (``pytetwild.tetrahedralize``; part of the tet cache key): ``epsilon`` (envelope
    size relative to the bounding box) and ``coarsen``."""

    epsilon: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] | None = None
    coarsen: bool | None = None

    def options(self) -> dict[str, Any]:
        """The options that are set."""
        return {k: v for k, v in (("epsilon", self.epsilon), ("coarsen", self.coarsen)) if v is not None}


class ParamLoopSpec(_Strict):
    """Re-anchoring limits of the parameterisation: ``max_iters`` for ``f_our`` (Dirichlet), ``init_max_iters``
    for ``f_init``, ``phase1_max_iters`` per regional phase-I (solved with ``phase1_solver``); ``tol`` the
    relative objective decrease that stops a loop (null: matched to the solver)."""

    max_iters: Annotated[int, Field(ge=1)] = 20
    init_max_iters: Annotated[int, Field(ge=1)] = 20
    phase1_max_iters: Annotated[int, Field(ge=1)] = 30
    phase1_solver: str = "CLARABEL"
    tol: Positive | None = None


class ParameterizationConfig(RunConfigBase):
    """Volumetric parameterisation onto the cube ``[-1/2, 1/2]³`` with conformal distortion <= ``k``
    (paper §6.1, Figure 3, Table 1): :func:`singval.apps.parameterization.parameterize`.

    ``surface``: a sample (:data:`PARAM_SAMPLES`) or a closed genus-0 surface file. ``edge_length_fac``:
    fTetWild's target edge length relative to the bounding-box diagonal (smaller: more tets);
    ``max_faces`` decimates the surface first. ``color_by`` picks the scalars of ``figure3.png``.
    """

    app: Literal["parameterization"]
    surface: str
    edge_length_fac: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.05
    max_faces: Annotated[int, Field(ge=100)] | None = None
    tetwild: TetWildSpec = Field(default_factory=TetWildSpec)
    k: Finite = 3.0
    balance_steps: Annotated[int, Field(ge=0)] = 0
    init: Literal["asap", "ball", "harmonic"] = "asap"
    loop: ParamLoopSpec = Field(default_factory=ParamLoopSpec)
    cache: bool = True
    color_by: Literal["distortion", "dirichlet"] = "distortion"

    @field_validator("surface")
    @classmethod
    def _surface(cls, v: str, info: ValidationInfo) -> str:
        return _surface_ref(v, info, PARAM_SAMPLES)

    @field_validator("k")
    @classmethod
    def _k(cls, v: float) -> float:
        if v <= 1:
            raise ValueError(f"k must be > 1: no map onto a cube is conformal (k = 1); got {v:g} (Table 1 uses "
                             "4 to 20)")
        return v


class IcpDeformationSpec(_Strict):
    """A synthetic target with known correspondence (:func:`singval.apps.nonrigid_icp.make_pair`): the source
    resampled (``resample`` × its mean edge length; 0 keeps its vertices), a ball of radius ``missing`` ×
    diagonal cut out, deformed by ``kind`` (bend, twist, random) at ``strength``, moved rigidly
    (``rotation_deg``, ``translation`` × diagonal), plus Gaussian ``noise`` × diagonal; all seeded."""

    kind: Literal["bend", "twist", "random"]
    seed: int = 0
    strength: NonNegative = 1.0
    noise: NonNegative = 0.002
    resample: NonNegative = 1.25
    missing: Annotated[float, Field(ge=0, lt=0.5, allow_inf_nan=False)] = 0.12
    rotation_deg: Finite = 25.0
    translation: NonNegative = 0.1


class IcpCorrespondenceSpec(_Strict):
    """Pairing, rejection and weights (``nonrigid_icp.CorrespondenceOptions``, same keys and defaults)."""

    mode: Literal["point", "plane"] = "plane"
    plane_blend: Annotated[float, Field(ge=0, le=1)] = 0.1
    target_share: Annotated[float, Field(ge=0, lt=1)] = 0.5
    reject_distance: Positive | None = 0.1
    reject_factor: Positive | None = None
    reject_angle: Positive | None = 60.0
    reject_boundary: bool = True
    feature_sigma: Positive | None = None


class IcpEnclosingSpec(_Strict):
    """The auxiliary tet mesh M around the source: a ``voxel`` mesh (at most ``max_tets`` tets, or
    ``resolution`` cells along the longest axis) or an ``offset`` surface tetrahedralised by fTetWild."""

    method: Literal["voxel", "offset"] = "voxel"
    resolution: Annotated[int, Field(ge=2)] | None = None
    max_tets: Annotated[int, Field(ge=6)] = 3000
    offset: Positive = 0.02
    edge_length_fac: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.06


class NonrigidIcpConfig(RunConfigBase):
    """Non-rigid ICP with bounded isometric distortion (paper §6.2, Figures 5–9):
    :func:`singval.apps.nonrigid_icp.register_surfaces`.

    ``source``: a sample (:data:`ICP_SOURCES`, decimated to ``source_faces`` triangles) or a surface file.
    The target is either ``deformation`` (a synthetic target made from the source, with ground truth) or
    ``target`` (a surface file or sample; no ground truth). ``method``: ``bsi`` (k⁽ⁿ⁾ = 1 + nΔ up to
    ``k_max``), ``baseline`` (decreasing arap weight ``lambda_r_max / delta_rⁿ`` down to ``lambda_r_min``)
    or ``amberg`` (trimesh). Every method is certified against bsi(``k_max``) without flips.
    """

    app: Literal["nonrigid_icp"]
    source: str
    source_faces: Annotated[int, Field(ge=0)] = 4000
    target: str | None = None
    deformation: IcpDeformationSpec | None = None
    method: Literal["bsi", "baseline", "amberg"] = "bsi"
    k_max: Finite = 1.5
    delta: Positive = 0.05
    n_iterations: Annotated[int, Field(ge=1)] | None = None
    extra_iterations: Annotated[int, Field(ge=0)] = 5
    inner_iterations: Annotated[int, Field(ge=1)] = 2
    lambda_f: Positive = 1.0
    lambda_s: NonNegative = 1e-3
    lambda_r_max: Positive = 1.0
    lambda_r_min: Positive = 1e-4
    delta_r: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 2.0
    correspondence: IcpCorrespondenceSpec = Field(default_factory=IcpCorrespondenceSpec)
    features: Literal["hks"] | None = None
    hks_times: Annotated[int, Field(ge=1)] = 8
    enclosing: IcpEnclosingSpec = Field(default_factory=IcpEnclosingSpec)
    rigid: Literal["pca", "centroid", "identity", "none"] = "pca"
    rescale: bool = False
    max_scale_ratio: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 3.0
    amberg_steps: list[Annotated[list[NonNegative], Field(min_length=4, max_length=4)]] | None = None
    sequence_steps: Annotated[int, Field(ge=2)] = 6

    @field_validator("source", "target")
    @classmethod
    def _surfaces(cls, v: str | None, info: ValidationInfo) -> str | None:
        return None if v is None else _surface_ref(v, info, ICP_SOURCES)

    @field_validator("k_max")
    @classmethod
    def _k_max(cls, v: float) -> float:
        if v < 1:
            raise ValueError(f"k_max must be >= 1 (it bounds σmax/s and s/σmin); got {v:g}")
        if v == 1:
            raise ValueError("k_max = 1 allows only global similarities, which the rigid alignment already gives; "
                             "use k_max > 1 (e.g. 1.5)")
        return v

    @model_validator(mode="after")
    def _one_target(self) -> NonrigidIcpConfig:
        if (self.target is None) == (self.deformation is None):
            raise ValueError("give exactly one of 'target' (a surface file or sample) or 'deformation' (a synthetic "
                             "target made from the source, e.g. {kind: bend, seed: 0})"
                             + ("; got both" if self.target is not None else ""))
        if self.lambda_r_min > self.lambda_r_max:
            raise ValueError(f"lambda_r_min ({self.lambda_r_min:g}) must not exceed lambda_r_max "
                             f"({self.lambda_r_max:g})")
        if self.amberg_steps is not None and self.method != "amberg":
            raise ValueError("'amberg_steps' only applies to method: amberg")
        return self


#: Every application model; the union below discriminates on ``app``.
APP_MODELS: tuple[type[RunConfigBase], ...] = (DeformationConfig, QuasiconformalConfig, RotationGeodesicConfig,
                                               KarcherMeanConfig, RotationExploreConfig, ParameterizationConfig,
                                               NonrigidIcpConfig)

AppConfig = Annotated[Union[DeformationConfig, QuasiconformalConfig, RotationGeodesicConfig,  # noqa: UP007
                            KarcherMeanConfig, RotationExploreConfig, ParameterizationConfig, NonrigidIcpConfig],
                      Field(discriminator="app")]

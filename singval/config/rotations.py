"""The rotation applications (paper §6.3): geodesics (eq. 21), Karcher means (eq. 22), the Figure 11 grid.

Rotations are written in one of scipy's ``Rotation.from_*`` forms and checked here (the runner turns them
into matrices); a ``matrix:`` is checked with the rotation apps' own rule and tolerance
(:data:`singval.options.ROTATION_ATOL`; :func:`singval.rotations.rotation_defects` computes the same
numbers). The apps' keys (``n_segments``, ``batch``, ``n_links``, ``shape``, ``warm_start``, ``loop``) are
:mod:`singval.options.rotations` (defaults, bounds and docs there).
"""

from __future__ import annotations

import itertools
import math
import re
from typing import Annotated, Any, Literal

from pydantic import (
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from singval.config.common import CertifySpec, Finite, RunConfigBase, options_model
from singval.config.common import Strict as _Strict
from singval.options.rotations import (
    EXPLORE,
    ROTATION_ATOL,
    ExploreOptions,
    GeodesicOptions,
    KarcherOptions,
    RotationLoopOptions,
)

__all__ = ["QUAT_NORM_TOL", "ROTATION_MATRIX_TOL", "EulerSpec", "KarcherMeanConfig", "RotationAppConfig",
           "RotationCertifySpec", "RotationExploreConfig", "RotationGeodesicConfig", "RotationLoopSpec",
           "RotationPairSpec", "RotationSpec"]


#: A quaternion is accepted when ``| ||q|| - 1 | <= QUAT_NORM_TOL`` and then normalised (so quaternions
#: written with 3-4 decimals work); beyond that it is an error unless the spec says ``normalize: true``.
QUAT_NORM_TOL = 1e-3
#: A matrix is accepted when ``max |RᵀR - I| <= ROTATION_MATRIX_TOL`` and ``|det R - 1| <= ROTATION_MATRIX_TOL``
#: (the rotation apps' own test: :data:`singval.options.ROTATION_ATOL`).
ROTATION_MATRIX_TOL = ROTATION_ATOL
_ROTATION_FORMS = ("axis_angle", "rotvec", "quat", "matrix", "euler", "mrp")
_EULER_SEQ = re.compile(r"^(?:[xyz]{1,3}|[XYZ]{1,3})$")
_FORMS_HELP = ("identity, or a mapping with one of axis_angle: [ax, ay, az, degrees], rotvec: [..] + degrees: "
               "true|false, quat: [x, y, z, w] (scalar last), matrix: [[..], [..], [..]], "
               "euler: {seq, angles, degrees}, mrp: [..]")
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]


def _defects(m: list[list[float]]) -> tuple[float, float]:
    """``(max |RᵀR - I|, det R)`` of a 3x3 list of rows, in plain Python.

    The same numbers as :func:`singval.rotations.rotation_defects` (numpy; a test compares them), which this
    layer may not import (DESIGN.md: config does not know numerics; ``tests/test_layering.py``).
    """
    orth = max(abs(sum(m[k][i] * m[k][j] for k in range(3)) - (1.0 if i == j else 0.0))
               for i in range(3) for j in range(3))
    det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
           - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
           + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    return orth, det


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
        orth, det = _defects(v)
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


_LoopKeys: Any = options_model(RotationLoopOptions, "_LoopKeys", module=__name__)


class RotationLoopSpec(_LoopKeys):
    __doc__ = RotationLoopOptions.__doc__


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


_GeodesicKeys: Any = options_model(GeodesicOptions, "_GeodesicKeys", base=RotationAppConfig, module=__name__)
_KarcherKeys: Any = options_model(KarcherOptions, "_KarcherKeys", base=RotationAppConfig, module=__name__)
_GridShape = Annotated[list[Annotated[int, Field(ge=2)]], Field(min_length=2, max_length=2)]
_ExploreKeys: Any = options_model(
    ExploreOptions, "_ExploreKeys", base=RotationAppConfig, module=__name__,
    shape=(_GridShape, Field(list(EXPLORE.shape), description="Rows and columns of the grid (each >= 2).")))


class RotationGeodesicConfig(_GeodesicKeys):
    """Discrete geodesic(s) between rotations (paper eq. 21): ``from`` -> ``to`` in ``n_segments`` steps.

    ``pairs`` adds more paths (a batch, solved jointly by default; ``batch: loop`` solves them one by
    one); with ``pairs`` the top-level ``from``/``to`` may be left out. Paths are ordered ``from``/``to``
    first, then ``pairs`` in order.
    """

    app: Literal["rotation_geodesic"]
    from_: RotationSpec | None = Field(default=None, alias="from")
    to: RotationSpec | None = None
    pairs: list[RotationPairSpec] = Field(default_factory=list)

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
        out = [("", self.from_, self.to)] if self.from_ is not None and self.to is not None else []  # both or neither
        return out + [(f"pairs.{i}.", p.from_, p.to) for i, p in enumerate(self.pairs)]


class KarcherMeanConfig(_KarcherKeys):
    """Weighted Karcher mean of rotations (paper eq. 22): chains of ``n_links`` segments to a shared end."""

    app: Literal["karcher_mean"]
    rotations: Annotated[list[RotationSpec], Field(min_length=1)]
    weights: list[Annotated[float, Field(ge=0, allow_inf_nan=False)]] | None = None

    _stack = field_validator("rotations", mode="before")(_rotation_list)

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


class RotationExploreConfig(_ExploreKeys):
    """The Figure 11 grid: bilinearly weighted Karcher means of four corners, next to Alexa's log-exp average."""

    app: Literal["rotation_explore"]
    corners: list[RotationSpec]

    _stack = field_validator("corners", mode="before")(_rotation_list)

    @field_validator("corners")
    @classmethod
    def _four(cls, v: list[RotationSpec]) -> list[RotationSpec]:
        if len(v) != 4:
            raise ValueError(f"needs exactly 4 rotations, in the order top-left, top-right, bottom-left, "
                             f"bottom-right; got {len(v)}")
        return v

"""Direct assembly of the anchored rows: small problems compiled by CVXPY once, not once per iteration.

Re-anchoring changes only the ``sigma_min`` LMIs ``sym(R_jᵀ A_j) ⪰ s_j I``. A :class:`DirectSession`
lowers the problem once with each such LMI replaced by two anchor-free equalities ``Y = vec(A)``,
``L = s`` on fresh variables, lets CVXPY compile that (``get_problem_data``), and then, for every
solve, appends the PSD rows ``svec(sym(R_jᵀ Y_j) − L_j I)`` built from the current anchors with
numpy/scipy to the compiled cone program before handing it to the solver through CVXPY's own
``solve_via_data`` / ``unpack_results`` (so statuses, values and the :class:`StepInfo` are those of
:class:`~singval.solvers.cvxpy_backend.CvxpySession`). Measured (docs/architecture.md decision 26):
the 5-link Karcher mean of 4 rotations spends ~80 % of its time in CVXPY's per-iteration compile;
a DPP-parameterised problem compiles once but that compile alone costs ~60 constant-mode compiles
(decision 3), so it is not used.

Applies to solvers whose CVXPY interface declares its PSD triangle format (SCS, Clarabel, MOSEK, COPT),
to problems whose compiled cones are zero/nonneg/SOC/PSD only (the anchored rows go last), up to
:data:`DIRECT_MAX_ANCHORS` anchor matrices; otherwise the session falls back to CVXPY's compile.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy import settings as s
from cvxpy.constraints.constraint import Constraint
from cvxpy.reductions.dcp2cone.cone_matrix_stuffing import ConeMatrixStuffing
from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver
from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC
from cvxpy.utilities.psd_utils import TriangleKind

from singval.atoms.anchor import Anchor
from singval.atoms.sigma_min import SigmaMin
from singval.errors import SolverError
from singval.lowering.rewrite import Rewriter
from singval.solvers.base import Session, StepInfo
from singval.solvers.cvxpy_solve import solve_compiled, step_info

__all__ = ["DIRECT_MAX_ANCHORS", "DirectSession", "direct_supported"]

#: Up to this many anchor matrices a CVXPY conic backend assembles the anchored rows itself
#: (:class:`DirectSession`); above it every iteration is compiled by CVXPY (``CvxpySession``).
DIRECT_MAX_ANCHORS = 256


def direct_supported(rewriter: Rewriter, solver: str) -> bool:
    """Whether :class:`DirectSession` may serve ``rewriter``'s problem with CVXPY solver ``solver``.

    Parameters
    ----------
    rewriter : Rewriter
    solver : str
        CVXPY's name of the solver.

    Returns
    -------
    bool
        Constant anchors, at least one and at most :data:`DIRECT_MAX_ANCHORS` anchor matrices, and a solver
        whose CVXPY interface declares its PSD triangle format.
    """
    cls = SOLVER_MAP_CONIC.get(solver.upper())
    if cls is None or getattr(cls, "PSD_TRIANGLE_KIND", None) is None:
        return False
    if rewriter.anchor_mode != "constant":
        return False
    if not 0 < rewriter.n_anchor_matrices <= DIRECT_MAX_ANCHORS:
        return False
    return any(isinstance(a, SigmaMin) for a in rewriter.atoms) and _anchors_only_in_lmis(rewriter.problem)


def _anchors_only_in_lmis(problem: cp.Problem) -> bool:
    """Whether every Anchor of ``problem`` is a ``sigma_min`` atom's anchor and nothing else.

    An anchor used elsewhere (e.g. the ARAP energy ``||A − R||²``) would be compiled into the
    anchor-free part as a constant, and go stale when re-anchored.
    """
    stack: list[object] = [problem.objective, *problem.constraints]
    seen: set[int] = set()
    while stack:
        node = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, Anchor):
            return False
        stack.extend(getattr(node, "args", []))  # a SigmaMin's anchor is not among its args
    return True


@dataclass
class _Block:
    """One anchored LMI: ``sym(R_jᵀ Y_j) ⪰ L_j I`` for ``j < m`` on the fresh variables ``Y``, ``L``."""

    atom: SigmaMin
    Y: cp.Variable  # the atom's argument: itself if a variable, else a (m*d*d,) row-major copy
    L: cp.Variable  # the level: the epigraph s itself, or (m,) = s - slack in phase-I
    m: int
    d: int


def _lowering_hook(blocks: list[_Block]) -> Callable[[SigmaMin, cp.Expression, cp.Expression],
                                                                list[Constraint]]:
    def hook(atom: SigmaMin, A: cp.Expression, level: cp.Expression) -> list[Constraint]:
        d = int(A.shape[-1])
        m = int(np.prod(A.shape[:-2], dtype=int))
        cons: list[Constraint] = []
        # a plain variable is used as it is (no copy, no equality rows): half the size of the rotation problems
        if isinstance(A, cp.Variable):
            Y = A
        else:
            Y = cp.Variable(m * d * d, name=f"sv_direct_Y{len(blocks)}")
            cons.append(cp.reshape(A, (m * d * d,), order="C") == Y)
        if isinstance(level, cp.Variable):
            L = level
        else:
            L = cp.Variable(m, name=f"sv_direct_L{len(blocks)}")
            cons.append((level if tuple(level.shape) == (m,) else cp.reshape(level, (m,), order="C")) == L)
        blocks.append(_Block(atom, Y, L, m, d))
        return cons

    return hook


def _f_positions(Y: cp.Variable, m: int, d: int) -> np.ndarray:
    """Position in CVXPY's (column-major) vector of ``Y`` of each row-major entry of the (m, d, d) stack."""
    shape = (m, d, d) if Y.ndim == 3 else ((d, d) if Y.ndim == 2 else (m * d * d,))
    return np.arange(m * d * d).reshape(shape, order="F").ravel()


def _svec_pattern(m: int, d: int, upper: bool, sqrt2: bool) -> tuple[np.ndarray, ...]:
    """Entries of ``svec(sym(R_jᵀ Y_j))`` for a stack of ``m`` blocks, as index arrays.

    Row ``r`` of block ``j`` (column-major triangle, ``d(d+1)/2`` rows per block) is ``M_ab``, ``a <= b``,
    scaled by ``√2`` off the diagonal when ``sqrt2``; ``M_ab = ½ Σ_c (R[c,a] Y[c,b] + R[c,b] Y[c,a])``.

    Returns
    -------
    rows, y_index, r_index : ndarray, shape (nnz,)
        Entry ``k`` is ``factor[k] * R.ravel()[r_index[k]]`` at (``rows[k]``, Y entry ``y_index[k]``),
        ``Y`` and ``R`` flattened row-major from (m, d, d).
    factor : ndarray, shape (nnz,)
    diag_rows : ndarray, shape (m * d,)
        Rows of the diagonal entries ``M_aa`` (where ``−L_j`` enters), block-major.
    """
    if upper:
        pairs = [(a, b) for b in range(d) for a in range(b + 1)]
    else:  # lower, column-major: (row r, col c) with r >= c is the pair (c, r)
        pairs = [(c, r) for c in range(d) for r in range(c, d)]
    T = len(pairs)
    off = np.sqrt(2.0) / 2.0 if sqrt2 else 0.5
    rows, yi, ri, fac = [], [], [], []
    for k, (a, b) in enumerate(pairs):
        for c in range(d):
            if a == b:
                rows.append(k)
                yi.append(c * d + a)
                ri.append(c * d + a)
                fac.append(1.0)
            else:
                rows += [k, k]
                yi += [c * d + b, c * d + a]
                ri += [c * d + a, c * d + b]
                fac += [off, off]
    base = np.arange(m)[:, None]
    rows_m = (base * T + np.asarray(rows)[None]).ravel()
    yi_m = (base * d * d + np.asarray(yi)[None]).ravel()
    ri_m = (base * d * d + np.asarray(ri)[None]).ravel()
    fac_m = np.broadcast_to(np.asarray(fac), (m, len(fac))).ravel()
    diag = np.asarray([k for k, (a, b) in enumerate(pairs) if a == b])
    diag_rows = (base * T + diag[None]).ravel()
    return rows_m, yi_m, ri_m, fac_m, diag_rows


class _Compiled:
    """The anchor-free cone program of one phase, and how to append the anchored rows to it."""

    def __init__(self, rewriter: Rewriter, solver: str, options: dict[str, Any], phase1: bool,
                 margin: float = 0.0) -> None:
        self.blocks: list[_Block] = []
        self.problem = rewriter.rewrite(phase1=phase1, min_lmi=_lowering_hook(self.blocks), margin=margin)
        self.data, self.chain, self.inverse = self.problem.get_problem_data(
            solver, canon_backend="SCIPY", verbose=False, solver_opts=options)
        dims = self.data[ConicSolver.DIMS]
        if dims.exp or getattr(dims, "p3d", None) or getattr(dims, "pnd", None):
            raise _NotDirect("exponential or power cones come after the PSD rows")
        offsets = self._var_offsets()
        cls = SOLVER_MAP_CONIC[solver]
        upper = cls.PSD_TRIANGLE_KIND == TriangleKind.UPPER
        A0 = sp.csc_matrix(self.data[s.A])
        A0.sum_duplicates()
        n0, n_z = A0.shape
        rows, cols = [], []
        self._value_parts: list[tuple[_Block, np.ndarray, np.ndarray, np.ndarray]] = []
        row0 = n0
        for b in self.blocks:
            if b.Y.id not in offsets or b.L.id not in offsets:
                raise _NotDirect("a lowered variable was eliminated by CVXPY")
            r, yi, ri, fac, diag_rows = _svec_pattern(b.m, b.d, upper, bool(cls.PSD_SQRT2_SCALING))
            # s = b − A z = svec(M): A = −svec(sym(Rᵀ Y)) + svec(L I), b = 0
            rows += [row0 + r, row0 + diag_rows]
            cols += [offsets[b.Y.id] + _f_positions(b.Y, b.m, b.d)[yi],
                     offsets[b.L.id] + np.repeat(np.arange(b.m), b.d)]  # L: shape () or (m,), one order
            self._value_parts.append((b, ri, -fac, np.ones(diag_rows.size)))
            row0 += b.m * b.d * (b.d + 1) // 2
        coo0 = A0.tocoo()
        all_rows = np.concatenate([coo0.row, *rows])
        all_cols = np.concatenate([coo0.col, *cols])
        nnz = all_rows.size
        order = sp.csc_matrix((np.arange(1, nnz + 1, dtype=float), (all_rows, all_cols)), shape=(row0, n_z))
        if order.nnz != nnz:
            raise _NotDirect("anchored rows overlap the compiled rows")
        self._perm = order.data.astype(np.int64) - 1
        self._indices, self._indptr, self._shape = order.indices, order.indptr, order.shape
        self._base_values = coo0.data
        self._b = np.concatenate([self.data[s.B], np.zeros(row0 - n0)])
        self._dims = copy.copy(dims)
        self._dims.psd = list(dims.psd) + [b.d for b in self.blocks for _ in range(b.m)]

    def _var_offsets(self) -> dict[int, int]:
        for red, inv in zip(self.chain.reductions, self.inverse, strict=True):
            if isinstance(red, ConeMatrixStuffing):
                return dict(inv.var_offsets)
        raise _NotDirect("no ConeMatrixStuffing in CVXPY's chain")

    def data_for_anchors(self) -> dict[str, Any]:
        """The solver's data with the anchored PSD rows for the anchors' current values appended."""
        parts = [self._base_values]
        for b, ri, fac, ones in self._value_parts:
            R = np.asarray(b.atom.anchor.value, dtype=float).reshape(-1)
            parts += [fac * R[ri], ones]
        vals = np.concatenate(parts)[self._perm]
        data = dict(self.data)
        data[s.A] = sp.csc_matrix((vals, self._indices, self._indptr), shape=self._shape)
        data[s.B] = self._b
        data[ConicSolver.DIMS] = self._dims
        return data


class _NotDirect(Exception):
    """The compiled problem cannot take appended anchored rows (the session falls back to CVXPY's compile)."""


class DirectSession(Session):
    """CVXPY compiles the anchor-free part once per phase; the anchored PSD rows are assembled per solve.

    Parameters
    ----------
    rewriter : Rewriter
    solver : str
        CVXPY's name of the solver.
    options : dict
        Solver options.
    warm_start, verbose : bool
        As for :class:`~singval.solvers.cvxpy_backend.CvxpySession`.
    margin : float
        LMI tightening (first-order solvers), see ``Rewriter.rewrite``.
    fallback : callable, optional
        Makes the session used when the problem cannot be assembled directly (a compile per solve).
    """

    def __init__(self, rewriter: Rewriter, solver: str, options: dict[str, Any], *, warm_start: bool, verbose: bool,
                 margin: float = 0.0, fallback: Callable[[], Session] | None = None) -> None:
        self.rewriter = rewriter
        self._make_fallback = fallback
        self.margin = float(margin)
        self.solver = solver.upper()
        self.options = dict(options)
        self.warm_start = warm_start
        self.verbose = verbose
        self._compiled: dict[bool, _Compiled | None] = {}
        self._caches: dict[bool, dict[str, Any]] = {False: {}, True: {}}
        self._fallback: Session | None = None
        self.fallback_reason: str | None = None

    def _compile(self, phase1: bool) -> _Compiled | None:
        if phase1 not in self._compiled:
            try:
                self._compiled[phase1] = _Compiled(self.rewriter, self.solver, self.options, phase1,
                                                   0.0 if phase1 else self.margin)
            except _NotDirect as exc:
                self.fallback_reason = str(exc)
                self._compiled[phase1] = None
            except cp.error.SolverError as exc:  # pragma: no cover - depends on the installed solver
                raise SolverError(f"{self.solver} cannot take this problem: {exc}", solver=self.solver) from exc
        return self._compiled[phase1]

    def solve(self, phase1: bool = False) -> StepInfo:
        t0 = time.perf_counter()
        comp = self._compile(phase1)
        if comp is None:
            if self._fallback is None:
                if self._make_fallback is None:
                    raise SolverError(f"{self.solver}: this problem cannot be assembled directly "
                                      f"({self.fallback_reason}) and no fallback session was given.",
                                      solver=self.solver)
                self._fallback = self._make_fallback()
            return self._fallback.solve(phase1=phase1)
        data = comp.data_for_anchors()
        t2 = time.perf_counter()
        t3 = solve_compiled(comp.problem, data, comp.chain, comp.inverse, self.solver, self.options,
                            self._caches[phase1], warm_start=self.warm_start, verbose=self.verbose)
        return step_info(comp.problem, self.rewriter.scale_of(phase1), compile_time=t2 - t0, solve_time=t3 - t2,
                         extra={"direct": True})

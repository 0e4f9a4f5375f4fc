# cvxpy 1.9.3: PSD constraint emitted by a *custom* atom's canonicaliser is never
# converted PSD->SvecPSD, so A has n*n rows per cone but the cone dims say n(n+1)/2.
import warnings; warnings.filterwarnings("ignore")
import numpy as np, cvxpy as cp
from cvxpy.atoms.atom import Atom
from cvxpy.reductions.dcp2cone.canonicalizers import CANON_METHODS

def lmi(t, X):  # [[t I, X], [X^T, t I]] for X of shape (..., n, n), t of shape (...)
    k = X.ndim - 2; n = X.shape[-1]
    T = cp.multiply(cp.reshape(t, t.shape + (1, 1), order="C"), np.eye(n).reshape((1,) * k + (n, n)))
    Xt = cp.permute_dims(X, tuple(range(k)) + (k + 1, k)) if k else X.T
    return cp.concatenate([cp.concatenate([T, X], axis=k + 1), cp.concatenate([Xt, T], axis=k + 1)], axis=k)

class bsigma(Atom):  # batched sigma_max: (..., n, n) -> (...)
    def shape_from_args(self): return self.args[0].shape[:-2]
    def sign_from_args(self): return (True, False)
    def is_atom_convex(self): return True
    def is_atom_concave(self): return False
    def is_incr(self, i): return False
    def is_decr(self, i): return False
    def numeric(self, v): return np.linalg.norm(v[0], 2, axis=(-2, -1))
    def _grad(self, v): return None

def bsigma_canon(expr, args, solver_context=None):
    t = cp.Variable(expr.shape)
    return t, [lmi(t, args[0]) >> 0]
CANON_METHODS[bsigma] = bsigma_canon

def run(tag, prob, ref):
    for s in ("SCS", "CLARABEL"):
        try: print(f"{tag:28s} {s:8s} {prob.solve(solver=s):.5f}  (numpy {ref:.5f})")
        except Exception as e: print(f"{tag:28s} {s:8s} FAILED: {type(e).__name__}: {str(e)[:70]}")

rng = np.random.default_rng(0)
for shape in [(5, 3, 3), (3, 3)]:            # batched (m=5) and single 2-D matrix
    A = rng.standard_normal(shape); ref = np.linalg.svd(A, compute_uv=False)[..., 0].sum()
    X, t = cp.Variable(shape), cp.Variable(shape[:-2])
    run(f"{shape} user-level M>>0", cp.Problem(cp.Minimize(cp.sum(t)), [lmi(t, X) >> 0, X == A]), ref)
    p = cp.Problem(cp.Minimize(cp.sum(bsigma(X))), [X == A])
    run(f"{shape} custom atom (objective)", p, ref)
    run(f"{shape} custom atom (constraint)", cp.Problem(cp.Minimize(cp.sum(t)), [bsigma(X) <= t, X == A]), ref)
    d = p.get_problem_data("SCS")[0]
    print(f"   SCS data: A rows={d['A'].shape[0]}, cone rows={d['dims'].zero + sum(k*(k+1)//2 for k in d['dims'].psd)}"
          f", chain={[type(r).__name__ for r in p._construct_chain(solver='SCS').reductions]}")

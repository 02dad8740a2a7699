"""Numerical helpers of the property checks: norms, finite differences, bound refinement, rank.

Norms: the Euclidean norm for vectors, the induced 2-norm (largest singular
value) for matrices.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "FD_STEP",
    "RANK_RTOL",
    "REFINE_EVALS",
    "REFINE_STARTS",
    "derivative",
    "eig_sym",
    "norm2",
    "rank",
    "refine",
    "worst",
]

# Step [rad or m] of the fourth-order central difference in joint
# coordinates: truncation ~h^4 and rounding ~eps/h balance near 1e-3. A
# second-order stencil (h ~ 1e-5) left errors of 1e-7 on arms whose M varies
# little (double pendulum): rounding of the constant part of M.
FD_STEP = 1e-3
# Evaluation budget of one local refinement (one start).
REFINE_EVALS = 400
# Number of worst samples a refinement starts from.
REFINE_STARTS = 3
# Relative threshold on singular values (columns normalized) for the
# numerical rank of a stacked regressor.
RANK_RTOL = 1e-9


def eig_sym(M) -> np.ndarray:
    """Eigenvalues (ascending) of the symmetric part of a matrix or a stack of matrices."""
    return np.linalg.eigvalsh(0.5 * (M + np.swapaxes(M, -1, -2)))


def norm2(A) -> np.ndarray:
    """Induced 2-norm of a matrix or a stack of matrices."""
    return np.linalg.norm(A, ord=2, axis=(-2, -1))


def worst(values, n: int = REFINE_STARTS) -> np.ndarray:
    """Indices of the ``n`` largest values, largest first."""
    return np.argsort(values)[::-1][: min(n, len(values))]


def derivative(fun, x, d, h):
    """Directional derivative of fun at x along d, fourth-order central difference."""
    return (8 * (fun(x + h * d) - fun(x - h * d)) - (fun(x + 2 * h * d) - fun(x - 2 * h * d))) / (
        12 * h
    )


def refine(fun, starts, lo, hi, max_evals):
    """Local maximization of fun from each start within the box [lo, hi].

    Compass (pattern) search: try +-step along each coordinate, move on any
    improvement, halve the step otherwise. It needs no gradient, which suits
    the objectives here (largest eigenvalue, 2-norm: not smooth where two
    singular values cross), and it makes no BLAS calls (OpenBLAS threads
    woken by a quasi-Newton method on tiny vectors cost more than the model
    evaluations on a loaded 2-core machine).

    Returns
    -------
    best : float
        The largest value found (-inf if none is finite).
    nfev : int
        Number of evaluations of fun.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    width = hi - lo
    best, nfev = -np.inf, 0
    for x0 in starts:
        x = np.clip(np.asarray(x0, float), lo, hi)
        fx = fun(x)
        nfev += 1
        step = 0.05 * width
        used = 0
        while used < max_evals and np.max(step / width) > 1e-7:
            moved = False
            for k in range(x.size):
                for sgn in (1.0, -1.0):
                    y = x.copy()
                    y[k] = min(max(y[k] + sgn * step[k], lo[k]), hi[k])
                    if y[k] == x[k]:
                        continue
                    fy = fun(y)
                    used += 1
                    if fy > fx:
                        x, fx, moved = y, fy, True
                        break
            if not moved:
                step = step / 2
        nfev += used
        if np.isfinite(fx):
            best = max(best, float(fx))
    return best, nfev


def rank(Y):
    """Numerical rank of Y with its columns normalized.

    Columns at rounding level (a parameter with no effect, evaluated as a
    difference of two model evaluations) are dropped before normalizing:
    normalized, their noise would count as rank.
    """
    norms = np.linalg.norm(Y, axis=0)
    nz = norms > RANK_RTOL * norms.max(initial=0.0)
    if not np.any(nz):
        return 0
    s = np.linalg.svd(Y[:, nz] / norms[nz], compute_uv=False)
    return int(np.sum(s > RANK_RTOL * s[0]))

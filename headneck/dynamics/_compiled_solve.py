"""The compiled reduced solve of the right-hand side and the Jacobian: ``M_r = Gᵀ M G`` over ``G``'s non-zeros
(:func:`gram_row`), ``M_r q̈ = Gᵀ (τ − c)`` (:func:`_reduced_solve`) and its Cholesky factor and triangular solves
(:func:`cholesky`, :func:`cholesky_solve`), for :mod:`headneck.dynamics._compiled_rhs`,
:mod:`headneck.dynamics._compiled_jacobian` and the derived outputs' tree kernels
(:mod:`headneck.simulation.tree_kernels`). Moved from :mod:`headneck.dynamics._compiled` (which re-exports the
names); the numpy twins are those of the kernels that call them (``numpy.linalg.solve`` of ``M_r``)."""

import math

import numpy as np
from numba import njit

from ..muscles._numba_bezier import _JIT

__all__ = ["gram_row", "_reduced_solve", "cholesky", "cholesky_solve", "cholesky_solve_rows"]


@njit(**_JIT)
def gram_row(G, g_ptr, g_rows, a, i, j0, upper, out):
    """Entries ``(i, j)``, ``j >= j0``, of ``Gᵀ a G`` into ``out[j]``, over ``G``'s non-zeros (``g_rows[g_ptr[i]:g_ptr[i +
    1]]``: column ``i``'s rows, ascending; ``upper``: ``a`` symmetric, its upper triangle read). Each entry is summed
    from 0.0 in one fixed order, the rows of column ``i`` outer and those of column ``j`` inner; the entries' sums are
    interleaved (one row of column ``i`` at a time for every ``j``), so their chains of dependent additions overlap
    instead of running one after the other."""
    nq = G.shape[1]
    for j in range(j0, nq):
        out[j] = 0.0
    for ia in range(g_ptr[i], g_ptr[i + 1]):
        k = g_rows[ia]
        gk = G[k, i]
        for j in range(j0, nq):
            s = out[j]
            for jb in range(g_ptr[j], g_ptr[j + 1]):
                m = g_rows[jb]
                s += gk * (a[k, m] if (k <= m or not upper) else a[m, k]) * G[m, j]
            out[j] = s


@njit(**_JIT)
def _reduced_solve(m, c, G, g_ptr, g_rows, tau, mr, rhs_r, qdd, L):
    """``M_r q̈ = Gᵀ (τ − c)`` with ``M_r = Gᵀ M G`` (``m``'s upper triangle read) into ``mr`` and ``qdd``,
    by Cholesky (``rhs_r`` work); returns False when ``M_r`` is not positive definite. ``g_rows[g_ptr[i]:g_ptr[i +
    1]]``: the rows of ``G``'s non-zero entries in column ``i``, ascending (:func:`headneck.dynamics.fused.column_rows`;
    the products with its zeros are not formed); ``L`` (nq, nq) work: the Cholesky factor (lower triangle)."""
    nq = G.shape[1]
    for i in range(nq):
        gram_row(G, g_ptr, g_rows, m, i, i, True, mr[i])
        for j in range(i + 1, nq):
            mr[j, i] = mr[i, j]
        s = 0.0
        for ia in range(g_ptr[i], g_ptr[i + 1]):
            a = g_rows[ia]
            s += G[a, i] * (tau[a] - c[a])
        rhs_r[i] = s
    # Cholesky M_r = L Lᵀ (mr stays whole), then the two triangular solves
    if not cholesky(mr, L):
        return False
    cholesky_solve(L, rhs_r, qdd)
    return True


@njit(**_JIT)
def cholesky(a, L):
    """The lower Cholesky factor of the symmetric positive definite ``a`` (lower triangle read) into ``L``'s lower
    triangle; False (``L`` partly written) when ``a`` is not positive definite."""
    nq = a.shape[0]
    for j in range(nq):
        s = a[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, nq):
            s = a[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


@njit(**_JIT)
def cholesky_solve(L, b, y):
    """``L Lᵀ y = b`` by the two triangular solves (``L`` from :func:`cholesky`; ``y`` may be ``b``)."""
    nq = L.shape[0]
    for i in range(nq):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(nq - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, nq):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]


@njit(**_JIT)
def cholesky_solve_rows(L, b, rows, n_rows, skip_zero):
    """:func:`cholesky_solve` in place on each row ``r`` of ``rows[:n_rows]`` of the 2-D ``b`` (``L Lᵀ y = b[r]``,
    ``y`` into ``b[r]``; the same operations in the same order), skipping the rows that are all zero when
    ``skip_zero``; without a view of each row or a call per row (numba counts references to both: ~10 atomic
    operations a row). Returns how many rows it solved, those rows moved to the front of ``rows`` (in order)."""
    nq = L.shape[0]
    n_solved = 0
    for t in range(n_rows):
        r = rows[t]
        if skip_zero:
            nonzero = False
            for i in range(nq):
                if b[r, i] != 0.0:
                    nonzero = True
                    break
            if not nonzero:
                continue
        for i in range(nq):
            s = b[r, i]
            for k in range(i):
                s -= L[i, k] * b[r, k]
            b[r, i] = s / L[i, i]
        for i in range(nq - 1, -1, -1):
            s = b[r, i]
            for k in range(i + 1, nq):
                s -= L[k, i] * b[r, k]
            b[r, i] = s / L[i, i]
        rows[n_solved] = r
        n_solved += 1
    return n_solved

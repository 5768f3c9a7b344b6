"""The run's constant states taken out of the solver's state: an exact reduction of ``ẋ = f(t, x)``.

A contributor may declare, for a run from ``x0``, which of its own states are constant for all ``t``
(their derivative is identically zero whatever the rest of the state does), with the optional method

``constant_states(own_state0) -> bool array (n_states,)``
    True for the own states that keep their initial value ``own_state0`` for the whole run.

(:meth:`headneck.forces.muscles.Muscles.constant_states`: the activations at a constant excitation
equal to them, at the fixed point of the activation ODE.) With ``F`` the frozen states and ``K`` the
others, the reduced system is

    ẋ_K = f_K(t, E(x_K)),   ∂ẋ_K/∂x_K = J[K, K],

``E`` embedding ``x_K`` beside the constants ``x0[F]``: the same solution on ``K`` (``f_F = 0`` keeps
``x_F = x0[F]`` exactly), with a smaller iteration matrix for the stiff solver (84 x 84 instead of
156 x 156 for the 72 compliant muscles of the HYOID model at a constant excitation).

The solver's error control is unchanged where its norm is a maximum over the states: LSODA's error test
and Newton convergence use the weighted max norm (ODEPACK's ``vmnorm``; Petzold 1983, SIAM J. Sci. Stat.
Comput. 4(1):136-148, doi:10.1137/0904010), in which a frozen state's local error and Newton correction
(exactly zero) count for nothing. One test sees the removed columns: LSODA's switch from BDF back to
Adams compares a weighted row-sum norm of the Jacobian (``fnorm``), whose rows lose the frozen
columns, so that switch may come at another step (the results then differ by O(rtol)). SciPy's BDF and
Radau use an RMS norm over all states, in which the frozen states' zeros dilute every error by
sqrt(k / n): removing them is a different (stricter) run, so :func:`reduction_for` reduces LSODA runs
only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Reduction", "frozen_mask", "reduction_for", "REDUCIBLE_METHODS"]

#: The solvers whose error test and Newton convergence use a max norm over the states (see the module
#: docstring): their run with the frozen states removed is the same run.
REDUCIBLE_METHODS = ("LSODA",)


def frozen_mask(system, x0):
    """The states (n_states,) bool of ``system`` (a :class:`~headneck.dynamics.system.HeadNeckSystem`)
    that stay at ``x0`` [state units] for all t: each contributor's ``constant_states`` of its slice
    of ``x0`` (a contributor without it freezes nothing); ``[q, q̇]`` are never frozen."""
    x0 = np.asarray(x0, float)
    mask = np.zeros(system.n_states, dtype=bool)
    for c, sl in zip(system.contributors, system.slices):
        declare = getattr(c, "constant_states", None)
        if declare is None or sl.stop == sl.start:
            continue
        own = np.asarray(declare(x0[sl].copy()), dtype=bool)
        if own.shape != (sl.stop - sl.start,):
            raise ValueError(f"{type(c).__name__}.constant_states returned shape {own.shape}; expected "
                             f"({sl.stop - sl.start},), one flag per own state")
        mask[sl] = own
    return mask


def _runs(index):
    """The maximal runs of consecutive values of a sorted index array, as ``(start, stop)`` pairs."""
    if index.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(index) != 1) + 1
    starts = np.concatenate([[0], cuts])
    stops = np.concatenate([cuts, [index.size]])
    return [(int(index[a]), int(index[b - 1]) + 1) for a, b in zip(starts, stops)]


class Reduction:
    """``fun`` and ``jac`` of the full state restricted to the states not in ``frozen`` (see the module
    docstring).

    Parameters
    ----------
    fun : callable
        The full right-hand side ``fun(t, x) -> (n,)`` [state units / s].
    jac : callable or None
        The full Jacobian ``jac(t, x) -> (n, n)`` [1/s and the state units' ratios].
    x0 : ndarray (n,)
        The initial state; the frozen states keep its values [state units].
    frozen : ndarray (n,) bool
        The constant states (:func:`frozen_mask`).
    kept_jacobian : callable, optional
        ``kept_jacobian(keep) -> jac_k(t, x)``: ``J(t, x)[keep, keep]`` at the full state ``x`` formed directly
        (:meth:`headneck.dynamics.system.HeadNeckSystem.kept_jacobian`); None: cut out of ``jac``.
    kept_rhs : callable, optional
        ``kept_rhs(keep, x0) -> fun_k(t, xr)`` or None: ``f(t, E(xr))[keep]`` formed directly
        (:meth:`headneck.dynamics.system.HeadNeckSystem.kept_rhs`); None (or None from it): embedded and cut here.

    Attributes
    ----------
    keep : ndarray of int
        The full state's indices of the reduced state, in order.
    x0 : ndarray (len(keep),)
        The reduced initial state.
    n_frozen : int
        How many states were taken out.
    """

    def __init__(self, fun, jac, x0, frozen, kept_jacobian=None, kept_rhs=None):
        full0 = np.array(x0, dtype=float)
        frozen = np.asarray(frozen, dtype=bool)
        if frozen.shape != full0.shape:
            raise ValueError(f"the frozen mask has shape {frozen.shape}; the state {full0.shape}")
        self.frozen = frozen.copy()
        self.keep = np.flatnonzero(~frozen)
        self.n_full = full0.size
        self.n_frozen = int(frozen.sum())
        self.full0 = full0
        self.x0 = full0[self.keep].copy()
        self._fun, self._jac = fun, jac
        # the one full state buffer each call fills (frozen entries set once): a Jacobian right after the
        # right-hand side at the same point sees the same full state (the system's reuse of that call)
        self._buffer = full0.copy()
        # the kept states as a few contiguous runs ([q, q̇] and the fiber lengths for the muscles): the
        # Jacobian's sub-matrix copied block by block instead of a fancy index over every entry
        runs = _runs(self.keep)
        offsets = np.cumsum([0] + [b - a for a, b in runs])
        self._blocks = [(slice(a, b), slice(int(o), int(o) + b - a)) for (a, b), o in zip(runs, offsets)]
        self.fun = self._reduced_fun
        if kept_rhs is not None:
            self.fun = kept_rhs(self.keep, full0) or self._reduced_fun
        self.jac = None if jac is None else self._reduced_jac
        if jac is not None and kept_jacobian is not None:
            kept = kept_jacobian(self.keep)
            self.jac = lambda t, xr: kept(t, self.embed(xr))

    def embed(self, xr):
        """The full state [state units] (the shared buffer: valid until the next call) of ``xr``."""
        buf = self._buffer
        for full, red in self._blocks:
            buf[full] = xr[red]
        return buf

    def _reduced_fun(self, t, xr):
        """``f(t, E(xr))[keep]`` [state units / s]."""
        return np.asarray(self._fun(t, self.embed(xr)))[self.keep]

    def _reduced_jac(self, t, xr):
        """``J(t, E(xr))[keep, keep]``, C-contiguous."""
        j = np.asarray(self._jac(t, self.embed(xr)))
        k = self.keep.size
        out = np.empty((k, k))
        for rf, rr in self._blocks:
            for cf, cr in self._blocks:
                out[rr, cr] = j[rf, cf]
        return out

    def expand(self, xs):
        """Sampled reduced states (m, len(keep)) -> full states (m, n) [state units], the frozen columns
        at their constant values."""
        xs = np.asarray(xs, float).reshape(-1, self.keep.size)
        full = np.empty((xs.shape[0], self.n_full))
        full[:] = self.full0
        full[:, self.keep] = xs
        return full


def reduction_for(system, x0, fun, jac, *, method="LSODA"):
    """The :class:`Reduction` of a run of ``system`` from ``x0`` with ``method``, or None when nothing is
    frozen or the method's error norm is not a max norm (:data:`REDUCIBLE_METHODS`)."""
    if method not in REDUCIBLE_METHODS:
        return None
    frozen = frozen_mask(system, x0)
    if not frozen.any():
        return None
    # the system's own sub-Jacobian when jac is its Jacobian, its own reduced right-hand side when fun is its rhs
    kept = getattr(system, "kept_jacobian", None) if jac is not None and jac == getattr(system, "jacobian", None) else None
    kept_rhs = getattr(system, "kept_rhs", None) if fun == getattr(system, "rhs", None) else None
    return Reduction(fun, jac, x0, frozen, kept, kept_rhs)

"""The compiled right-hand side's force sum: contributors that declare a compiled form are evaluated in
one numba call (the right-hand side's :func:`headneck.dynamics._compiled_rhs.rhs_kernel` on a packed plan;
:func:`headneck.dynamics._compiled.forces_kernel` for the generalized forces alone, :meth:`FusedForces.__call__`),
the others by their own ``__call__``.

The capability is a method a contributor may define (see :mod:`headneck.dynamics.contributor`),

    contributor.compiled_term() -> CompiledTerm or None,

naming one of the :data:`KINDS` this module's kernel evaluates and handing over its constant arrays;
the system never asks a contributor's class. A contributor without it (discs, ligaments, gravity, the
impact, a new one in its own module) is called as before and its force goes into the same ordered sum,
so the result is the generic sum's to the bit.

Units: SI (m, rad, N, N m).
"""

from __future__ import annotations

import threading
from typing import Callable, NamedTuple, Optional

import numpy as np

from . import kernels
from .contributor import declares_own

__all__ = ["CompiledTerm", "KINDS", "FusedForces"]

#: The compiled forms the kernel knows: ``"millard_muscles"`` (path geometry, Millard2012 evaluation,
#: Eq. (3) and ``−(∂l/∂θ)ᵀ F_T``; params ``(point_body, point_local, seg_from, seg_to, seg_muscle,
#: compliant, any_undamped, coef, breaks, ends, index, P, tau_a, tau_d, amin, length, dl, speed, xdot)``,
#: the last four the contributor's output buffers), ``"bushings"`` (params ``(b1, b2, k, d, cos_b)``),
#: ``"uniform_field"`` (the gravity term ``−g(θ)`` of a uniform field; params ``()``, ``inputs(t)`` the
#: field (3,) [m/s², ground frame], applied by Pinocchio's ``nonLinearEffects`` in the right-hand side;
#: the fields of several such terms add) and ``"point_force"`` (``J_pᵀ [F; r × F]`` of a force at a
#: point fixed on a body; params ``(body, point (3,) [m] in the body frame)``, ``inputs(t)`` the force
#: (3,) [N], ground frame).
KINDS = ("millard_muscles", "bushings", "uniform_field", "point_force")


class CompiledTerm(NamedTuple):
    """A contributor's compiled form (see the module docstring).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    params : tuple
        The kernel's constant arguments of that kind (arrays the contributor keeps; output buffers
        included).
    inputs : callable or None
        ``inputs(t) -> array or None``: the time-dependent input (the muscles' excitation, (n,) [-]);
        None from it means "not this time" (the contributor's own ``__call__`` is used instead).
    done : callable or None
        ``done(t, result)`` after the kernel, with its result (e.g. a validity check or a record of the
        evaluation: the muscles' get their evaluation block, the bushings' the smallest cosine of their middle
        angles or None); it may raise.
    constant : bool
        ``inputs(t)`` is the same array for every ``t`` (e.g. gravity's field): the right-hand side evaluates
        it once.
    along : tuple or None
        A ``"point_force"`` along a fixed direction: ``(magnitude, direction)``, ``magnitude(t)`` [N] a float and
        ``direction`` (3,) [-], ``inputs(t)`` being ``magnitude(t) * direction``; the kernels form that product
        themselves (the same multiplications, fewer Python operations per call).
    """

    kind: str
    params: tuple
    inputs: Optional[Callable] = None
    done: Optional[Callable] = None
    constant: bool = False
    along: Optional[tuple] = None


#: :func:`relative_columns`' results by their arguments' contents (a sweep worker builds a system per case of the
#: same model and muscles: ~4 ms of Python loops a case); the newest few kept, evicted and filled under
#: :data:`_RUNS_LOCK` (threads of a threaded Dask worker share them: two evicting at once raised KeyError)
_RUNS = {}
_RUNS_LOCK = threading.Lock()


def relative_columns(support, point_body, seg_from, seg_to, seg_muscle, n_muscles):
    """The joints on which each path segment's length depends, for
    :func:`headneck.dynamics._compiled_paths.path_kernel_sparse`, as runs of consecutive joints:
    ``(seg_runs, m_runs, runs)``, ``runs[seg_runs[s, 0]:seg_runs[s, 1]]`` (each row a ``start, stop`` pair) the
    joints that move one end of segment ``s`` and not the other (``support`` (n_bodies, nv), ``point_body`` each
    path point's body), ``runs[m_runs[m, 0]:m_runs[m, 1]]`` their union over muscle ``m``'s segments
    (``seg_muscle``). New arrays at each call; the same arguments give the same values, computed once."""
    args = [np.asarray(a) for a in (support, point_body, seg_from, seg_to, seg_muscle)]
    key = (int(n_muscles),) + tuple((a.dtype.str, a.shape, a.tobytes()) for a in args)
    with _RUNS_LOCK:
        hit = _RUNS.get(key)
    if hit is None:
        hit = _relative_columns(*args, n_muscles)
        with _RUNS_LOCK:
            while len(_RUNS) >= 8:
                _RUNS.pop(next(iter(_RUNS)))
            _RUNS[key] = hit
    return tuple(a.copy() for a in hit)


def _relative_columns(support, point_body, seg_from, seg_to, seg_muscle, n_muscles):
    """:func:`relative_columns` computed."""
    support = np.asarray(support)
    pb = np.asarray(point_body)
    rel = support[pb[np.asarray(seg_from)]] != support[pb[np.asarray(seg_to)]]
    own = np.zeros((n_muscles, support.shape[1]), dtype=bool)
    np.logical_or.at(own, np.asarray(seg_muscle), rel)
    ptr, runs = _mask_runs(np.concatenate([rel, own]))
    n_seg = rel.shape[0]
    return np.stack([ptr[:n_seg], ptr[1:n_seg + 1]], axis=1), np.stack([ptr[n_seg:-1], ptr[n_seg + 1:]], axis=1), runs


def _mask_runs(masks):
    """The runs of consecutive True entries of each row of the bool ``masks`` (rows, nv): ``(ptr, runs)``,
    ``runs[ptr[i]:ptr[i + 1]]`` row ``i``'s runs in order, each a ``start, stop`` pair of joint indices. ``runs`` is
    unsigned: numba then drops the negative-index wrap from the kernels' loops over a run (~1.4x faster)."""
    edges = np.diff(np.pad(masks.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    rows, starts = np.nonzero(edges == 1)  # row-major: each row's runs in order
    stops = np.nonzero(edges == -1)[1]
    ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=masks.shape[0]))]).astype(np.intp)
    return ptr, np.stack([starts, stops], axis=1).astype(np.uint64).reshape(-1, 2)


def end_columns(support, point_body, seg_from, seg_to):
    """Each path segment's relative joints split by the end they move, for
    :func:`headneck.dynamics._compiled_paths.path_kernel_ends`: ``(b_runs, a_runs, runs)``, ``runs[b_runs[s, 0]:b_runs[s,
    1]]`` (each row a ``start, stop`` pair of consecutive joints) the joints that move segment ``s``'s end ``seg_to[s]``
    and not its start ``seg_from[s]``, ``runs[a_runs[s, 0]:a_runs[s, 1]]`` the other way round (``support`` (n_bodies,
    nv), ``point_body`` each path point's body). New arrays at each call."""
    support = np.asarray(support) != 0
    pb = np.asarray(point_body)
    s_from, s_to = support[pb[np.asarray(seg_from)]], support[pb[np.asarray(seg_to)]]
    masks = np.empty((2 * s_from.shape[0], support.shape[1]), dtype=bool)  # per segment: its end's joints, then its start's
    masks[0::2], masks[1::2] = s_to & ~s_from, s_from & ~s_to
    ptr, runs = _mask_runs(masks)
    return np.stack([ptr[0:-1:2], ptr[1::2]], axis=1), np.stack([ptr[1::2], ptr[2::2]], axis=1), runs


def column_rows(G):
    """The non-zero entries of ``G`` (nv, nq) by column, for :func:`headneck.dynamics._compiled_solve._reduced_solve`:
    ``(g_ptr, g_rows)``, ``g_rows[g_ptr[i]:g_ptr[i + 1]]`` the rows (ascending) of column ``i``'s non-zeros."""
    nz = np.asarray(G).T != 0.0
    return np.concatenate([[0], np.cumsum(nz.sum(axis=1))]).astype(np.intp), np.nonzero(nz)[1].astype(np.intp)


_F8 = np.dtype(np.float64)
_IP = np.dtype(np.intp)


def _plain_vector(a, dtype=_F8):
    """True when ``a`` is of the one numba array type the right-hand side's entry point was compiled for: a float64
    (or ``dtype``), 1-D, C-contiguous, writeable and aligned :class:`numpy.ndarray` (read-only or unaligned arrays are
    other types)."""
    if type(a) is not np.ndarray or a.dtype is not dtype or a.ndim != 1:
        return False
    f = a.flags
    return f.c_contiguous and f.writeable and f.aligned


def _plain_matrix(a):
    """:func:`_plain_vector` for a 2-D array (the Jacobian's output)."""
    if type(a) is not np.ndarray or a.dtype is not _F8 or a.ndim != 2:
        return False
    f = a.flags
    return f.c_contiguous and f.writeable and f.aligned


def _entry_point(kernel, args):
    """The native entry point of ``kernel``'s overload for the types of ``args`` (numba's
    ``Dispatcher.overloads[signature].entry_point``: the compiled function without the dispatcher's typing of each
    argument), or None (not compiled for them, or a numba without this API)."""
    try:
        from numba import typeof

        return kernel.overloads[tuple(typeof(a) for a in args)].entry_point
    except (AttributeError, KeyError, TypeError, ValueError):
        return None


def _scalar_form(magnitude):
    """``magnitude``'s own form for a float time (its ``scalar_function()``, e.g.
    :meth:`headneck.forces.pulses.Pulse.scalar_function`: the same numbers with fewer Python operations a call), or
    ``magnitude`` itself."""
    form = getattr(magnitude, "scalar_function", None)
    return form() if callable(form) else magnitude


_EMPTY_I = np.zeros(0, dtype=np.intp)
_EMPTY_K = np.zeros((0, 3))


class FusedForces:
    """The ordered sum ``Σ_k τ_k`` [N m] of a system's contributors with the compiled terms in one call.

    Built by :meth:`of` when the compiled kernels are on and a contributor gives a
    ``"millard_muscles"`` term (None otherwise: the system sums generically). At most one term of each
    kind is compiled; a second one is called as an ordinary contributor.
    """

    def __init__(self, contributors, slices, nv, muscle, bushing, fields=(), points=()):
        self.contributors = contributors
        self.slices = slices
        self.nv = nv
        self.kernel = kernels.fused_forces()
        self.rows = np.zeros((len(contributors), nv))
        self.tau = np.zeros(nv)
        (self.m_index, self.m_term), b = muscle, bushing
        self.b_index, self.b_term = b if b is not None else (-1, None)
        mp = self.m_term.params
        self._m_params = mp[:5], mp[5:15], mp[15:18], mp[18]
        if self.b_term is not None:
            b1, b2, k, d, cos_b = self.b_term.params
        else:
            b1, b2, k, d, cos_b = _EMPTY_I, _EMPTY_I, _EMPTY_K, _EMPTY_K, np.ones(0)
        self._b_params = (self.b_index, b1, b2, k, d, cos_b)
        self.generic = [i for i in range(len(contributors)) if i not in (self.m_index, self.b_index)]
        # the whole right-hand side (:meth:`rhs`): the fields go to nonLinearEffects, the point forces
        # and the rest to :func:`headneck.dynamics._compiled_rhs.rhs_kernel`
        self.fields = [term for _, term in fields]
        self.points = [term for _, term in points]
        done = {self.m_index, self.b_index} | {i for i, _ in fields} | {i for i, _ in points}
        self.generic_rhs = [i for i in range(len(contributors)) if i not in done]
        self.rhs_kernel = kernels.fused_rhs()
        # rhs_kernel's entry point after its first call (:func:`_entry_point`): numba's dispatch types each argument
        # on every call, ~1 µs for the packed plan (not on numba's C fast path for arrays and scalars), a tenth of a
        # right-hand side's Pinocchio calls; the entry point does not check types, so it gets only a state and an
        # excitation of the type it was compiled for (:func:`_plain_vector`; the excitation the same object as last,
        # or checked), else the dispatcher; a TypeError from it (an entry point taking other arguments, in another
        # numba release) sends every later call to the dispatcher
        self._rhs_entry = None
        self._u_seen = None
        # the same for the Jacobian's direct form (:meth:`jacobian`)
        self._jac_entry = None
        self._u_seen_jac = None
        self._p_rows = np.array([i for i, _ in points], dtype=np.intp)
        self._p_body = np.array([int(t.params[0]) for _, t in points], dtype=np.intp)
        self._p_local = np.array([np.asarray(t.params[1], float) for _, t in points]).reshape(-1, 3)
        self._p_force = np.zeros((len(points), 3))
        # every point force along a fixed direction: the magnitudes per call, the kernels multiply
        self._p_along = bool(points) and all(t.along is not None for _, t in points)
        self._p_magnitudes = [_scalar_form(t.along[0]) for _, t in points] if self._p_along else []
        self._p_mag = np.zeros(len(points))
        self._p_dir = (np.array([np.asarray(t.along[1], float) for _, t in points]).reshape(-1, 3) if self._p_along
                       else np.zeros((len(points), 3)))
        self._field = np.zeros(3)
        self.rows_rhs = np.zeros((len(contributors), nv))  # the fields' rows stay zero
        #: the sum of the fields (3,) [m/s²] when every ``"uniform_field"`` term is constant (:meth:`field` then
        #: returns it without calling them), else None
        self.constant_field = None
        if all(term.constant for term in self.fields):
            self.constant_field = np.zeros(3)
            for term in self.fields:
                self.constant_field += term.inputs(0.0)
        self.plan = None  # the packed arguments of the compiled right-hand side and Jacobian (:meth:`bind`)
        # the compiled Jacobian (:meth:`jacobian`): compliant, damped muscles only (their ∂/∂l̇_MT terms vanish)
        compliant, any_undamped = mp[5], mp[6]
        self.jacobian_ready = bool(compliant) and not bool(any_undamped)
        self.jacobian_kernel, self.jacobian_fresh = kernels.fused_jacobian() if self.jacobian_ready else (None, None)

    @classmethod
    def of(cls, contributors, slices, nv):
        """The fused sum of ``contributors`` (with their state ``slices``), or None."""
        if not kernels.available():
            return None
        found, many = {}, {"uniform_field": [], "point_force": []}
        for i, c in enumerate(contributors):
            term = c.compiled_term() if declares_own(c, "compiled_term") else None
            if term is None or term.kind not in KINDS:
                continue
            if term.kind in many:
                many[term.kind].append((i, term))
            elif term.kind not in found:
                found[term.kind] = (i, term)
        if "millard_muscles" not in found:
            return None
        return cls(contributors, slices, nv, found["millard_muscles"], found.get("bushings"),
                   many["uniform_field"], many["point_force"])

    def __call__(self, snap, x):
        """``(τ, own-state derivatives in contributor order)``, or None when a term declines this call
        (its ``inputs`` gave None: the caller sums generically)."""
        u = self.m_term.inputs(snap.t)
        if u is None:
            return None
        rows, xdots = self.rows, []
        for i in self.generic:
            c, sl = self.contributors[i], self.slices[i]
            t_k, xd = c(snap, x[sl])
            rows[i] = t_k
            if xd is not None:
                xdots.append((i, xd))
        geo, mus, buf, xdot_m = self._m_params
        x = x if (x.flags.c_contiguous and x.dtype == np.float64) else np.ascontiguousarray(x, dtype=float)
        result = self.kernel(snap.rot, snap.org, snap.jac, snap.theta_dot, x, self.m_index,
                             self.slices[self.m_index].start, *geo, u, *mus, *buf, xdot_m, *self._b_params,
                             rows, self.tau)
        if self.m_term.done is not None:
            self.m_term.done(snap.t, result)
        if self.b_term is not None and self.b_term.done is not None:
            self.b_term.done(snap.t, None)
        xdots.append((self.m_index, xdot_m))
        xdots.sort(key=lambda p: p[0])
        return self.tau.copy(), [xd for _, xd in xdots]

    def excitation(self, t):
        """The muscles' input at ``t``, or None when the compiled right-hand side declines this call."""
        return self.m_term.inputs(t)

    def field(self, t):
        """The sum of the ``"uniform_field"`` terms' fields at ``t`` [m/s²] (3,) (zero without any)."""
        if self.constant_field is not None:
            return self.constant_field
        f = self._field
        f[:] = 0.0
        for term in self.fields:
            f += term.inputs(t)
        return f

    def bind(self, *, view, frames, moving, rot, org, jw, support, jac, ancestor, G, M, c, dtau_dq, dtau_dv, n_states,
             theta0, joints=None, owners=()):
        """Pack the compiled right-hand side's and Jacobian's arguments once (:attr:`plan`,
        :func:`headneck.dynamics._compiled_rhs.make_plan`): the system's kinematics buffers ``rot``, ``org``,
        ``jac``, its ``support``, ``ancestor`` and ``G``, the views over Pinocchio's Data that its calls update in
        place (``view`` the frame placements or None, rows ``frames`` of the bodies ``moving``; ``jw`` the joint
        Jacobian; ``M`` and ``c`` of ``crba`` and ``nonLinearEffects``, ``dtau_dq`` and ``dtau_dv`` of
        ``computeRNEADerivatives``), the compiled terms' arrays and this object's output and work buffers
        (``n_states`` the length of ``ẋ``; :attr:`a_th`, :attr:`a_thd`, :attr:`tau_cols` of :meth:`jacobian`; ``theta0``
        (nv,) [rad] the joint angles at q = 0, for :meth:`kept_rhs`; ``joints``: ``(omi, f_joint, f_local)`` the view
        over Pinocchio's joint placements and each moving body's joint and frame placement in it, or None: with them
        and ``view`` the compiled call forms the body placements from the joints' (:attr:`from_joints`: the caller
        then skips ``updateFramePlacements``)); ``owners``: the objects whose memory views among these arrays alias
        and do not keep alive (Pinocchio's Data: its ``M``, ``J``, ``nle``, ... have no ``base``).

        The plan holds borrowed views of its arrays (no references: :func:`headneck.dynamics._compiled_rhs.make_plan`),
        valid only while the arrays (and ``owners``) live. So the plan object itself keeps them (its ``keeps``
        attribute): whatever holds the plan (this object, :meth:`kept_rhs`'s closures) holds its memory. A second call
        raises RuntimeError: it would give this object new buffers while a plan of the first, held elsewhere, still
        reads and writes the old ones (build a new object instead)."""
        if self.plan is not None:
            raise RuntimeError("FusedForces.bind: this object is bound already (its plan reads the buffers of the "
                               "first bind; a second would leave that plan writing arrays no longer this object's): "
                               "build a new FusedForces")
        nv, nq = G.shape
        geo, mus, buf, xdot_m = self._m_params
        n = len(mus[-1])
        self.thd = np.zeros(nv)
        self.xdot = np.zeros(n_states)
        self.mr = np.empty((nq, nq))
        self.m_out = np.empty((kernels.evaluation_rows(), n))
        self.m_clamped = np.zeros(n, dtype=np.bool_)
        self.m_work = kernels.millard_workspace(n)  # the evaluation's work arrays, kept for the Jacobian
        self.a_th, self.a_thd, self.tau_cols = np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros((nv, n_states))
        self._all_states = np.arange(n_states, dtype=np.intp)  # the Jacobian's rows and columns: every state
        b_row, b1, b2, k, d, cos_b = self._b_params
        b_act, b_nact = (kernels.relative_joints(support, b1, b2) if self.b_term is not None
                         else (np.zeros((0, 1), dtype=np.intp), _EMPTY_I))
        self.placements = view is not None  # else the snapshot's own reads fill rot, org and jac
        if view is None:
            view = np.zeros((1, 12))
            view.flags.writeable = False
        #: the compiled call forms the body placements from Pinocchio's joint placements (no updateFramePlacements)
        self.from_joints = self.placements and joints is not None
        if self.from_joints:
            omi, f_joint, f_local = joints
        else:
            omi, f_joint, f_local = view, np.zeros(0, dtype=np.intp), np.zeros((0, 12))
        # a run on a reduced state (:meth:`kept_rhs`): the kept rows, the full and reduced states, the joint angles
        self._keep, self._n_keep = np.zeros(n_states, dtype=np.intp), np.zeros(1, dtype=np.intp)
        self._x_full, self._xr, self._xr_dot = np.zeros(n_states), np.zeros(n_states), np.zeros(n_states)
        self.th = np.zeros(nv)
        self.kept_owner = None  # the token of the :meth:`kept_rhs` run the plan's reduced-state rows are set for
        # the plan holds borrowed views of these arrays (no references to them: make_plan of
        # headneck.dynamics._compiled_rhs), so the plan's Python object keeps them (and the owners of views) alive
        arrays = (
            view, np.asarray(frames, np.intp), np.asarray(moving, np.intp), rot, org, jw, support, jac, ancestor,
            G, self.thd, M, c, self.m_index, self.slices[self.m_index].start, *geo, *mus, *buf, xdot_m, self.m_out,
            self.m_clamped, *self.m_work, b_row, b1, b2, k, d, cos_b, b_act, b_nact, self._p_rows, self._p_body, self._p_local,
            self._p_force, self._p_along, self._p_mag, self._p_dir, self.rows_rhs, self.tau, self.mr, np.empty(nq),
            self.xdot, dtau_dq, dtau_dv, self.a_th, self.a_thd, self.tau_cols,
            *relative_columns(support, geo[0], geo[2], geo[3], geo[4], n), *column_rows(G), self._keep, self._n_keep,
            self._x_full, self._xr, self._xr_dot, self.th, np.ascontiguousarray(theta0, dtype=float), omi,
            np.asarray(f_joint, dtype=np.intp), np.ascontiguousarray(f_local, dtype=float), self.from_joints,
            np.empty((len(geo[0]), 3)), np.empty((len(geo[0]), 3)), np.empty((nq, nq)),
            *end_columns(support, geo[0], geo[2], geo[3]))
        plan = kernels.fused_plan()(*arrays)
        plan.keeps = (arrays, tuple(owners))
        self.plan = plan

    def point_forces_call(self):
        """``points(t)`` (``t`` [s]): :meth:`point_forces` as the right-hand side on a reduced state calls it, the one magnitude of
        a single fixed-direction force set without the loop; None when there is nothing to set (no point force)."""
        if not self.points:
            return None
        if self._p_along and len(self._p_magnitudes) == 1:
            mag, (f,) = self._p_mag, self._p_magnitudes

            def points(t):
                mag[0] = f(t)

            return points
        return self.point_forces

    def after_call(self):
        """``after(t, ok, lowest)`` (:meth:`after`; ``t`` [s]) with the terms' ``done`` and the muscles' block bound once."""
        m_done = self.m_term.done
        b_done = self.b_term.done if self.b_term is not None else None
        block = (self.m_out, self.m_clamped)

        def after(t, ok, lowest):
            if m_done is not None:
                m_done(t, block)
            if b_done is not None:
                b_done(t, lowest)
            if not ok:
                raise np.linalg.LinAlgError("the reduced mass matrix is not positive definite (Cholesky)")

        return after

    def point_forces(self, t):
        """The ``"point_force"`` terms' forces [N] at ``t`` into the plan (before :meth:`rhs` or :meth:`jacobian`):
        their magnitudes when each has a fixed direction (the kernels multiply), else the forces."""
        if self._p_along:
            mag = self._p_mag
            for j, f in enumerate(self._p_magnitudes):
                mag[j] = f(t)
            return
        for j, term in enumerate(self.points):
            self._p_force[j] = term.inputs(t)

    def rhs(self, snap, x, u, t=None):
        """``(ẋ, M_r)`` in this object's buffers (overwritten by the next call) after Pinocchio's ``crba`` and
        ``nonLinearEffects`` (with :meth:`field` applied) wrote the mass matrix and the Coriolis/centrifugal terms
        [N m] into the Data bound by :meth:`bind`: the generic contributors by their ``__call__`` at ``snap``, the
        rest in one compiled call. Without a snapshot (``snap`` None: no generic contributor; ``t`` [s] given and
        :attr:`thd` holding the joint rates) the compiled call also reads the body placements, when
        :attr:`placements` says it can."""
        xdot = self.xdot
        if snap is not None:
            t = snap.t
            self.thd[:] = snap.theta_dot
            rows = self.rows_rhs
            for i in self.generic_rhs:
                sl = self.slices[i]
                t_k, xd = self.contributors[i](snap, x[sl])
                rows[i] = t_k
                if xd is not None:
                    xdot[sl] = xd
        self.point_forces(t)
        x = x if (x.flags.c_contiguous and x.dtype == np.float64) else np.ascontiguousarray(x, dtype=float)
        entry = self._rhs_entry
        if entry is not None and _plain_vector(x) and (u is self._u_seen or _plain_vector(u)):
            self._u_seen = u
            try:
                ok, lowest = entry(self.plan, x, u, snap is None)
            except TypeError:  # not numba's entry point of this release's form: the dispatcher from now on
                self._rhs_entry = None
                ok, lowest = self.rhs_kernel(self.plan, x, u, snap is None)
        else:
            ok, lowest = self.rhs_kernel(self.plan, x, u, snap is None)
            if self._u_seen is None and _plain_vector(x) and _plain_vector(u):
                self._u_seen = u
                self._rhs_entry = _entry_point(self.rhs_kernel, (self.plan, x, u, snap is None))
        self.after(t, ok, lowest)
        return xdot, self.mr

    def kept_rhs(self, keep, x0):
        """The compiled calls of a right-hand side on the reduced state (:mod:`headneck.dynamics.reduction`): ``keep``
        the full state's rows of the reduced state (ascending), ``x0`` the full state whose other rows stay constant.
        Returns ``(xr, state, run, x_full, th, xr_dot, token, claim)``: the plan's reduced-state buffer (the caller copies the
        reduced state into its first ``len(keep)`` entries), ``state()`` (:func:`headneck.dynamics._compiled_rhs.state_kernel`:
        the full state ``x_full`` and the joint angles ``th`` and rates :attr:`thd` for Pinocchio's calls), ``run(u)``
        (:func:`headneck.dynamics._compiled_rhs.kept_rhs_kernel` with the muscles' input ``u`` after Pinocchio's calls
        and :meth:`point_forces`: ``xr_dot`` the reduced rate, :attr:`xdot` the full one; returns ``(ok, lowest)`` for
        :meth:`after`), each at numba's entry point after its first call (:func:`_entry_point`), as :meth:`rhs` (and, as
        there, at the dispatcher for good once the entry point raises TypeError); ``claim()``
        sets the plan's rows and constant states to this run's again, needed when :attr:`kept_owner` is not ``token``
        (a later call of this method for another run)."""
        keep = np.asarray(keep, dtype=np.intp).copy()
        x0 = np.array(x0, dtype=float)
        token = object()

        def claim():
            """The plan's reduced-state rows and constant states set to this run's (another run of the same
            system may have set its own since)."""
            self._keep[:keep.size] = keep
            self._n_keep[0] = keep.size
            self._x_full[:] = x0
            self.kept_owner = token

        claim()
        plan = self.plan  # the closures below hold it and so the arrays it borrows (plan.keeps: :meth:`bind`)
        state_kernel, kept_kernel = kernels.fused_kept_rhs()
        entries = [None, None]

        def state():
            entry = entries[0]
            if entry is None:
                state_kernel(plan)
                entries[0] = _entry_point(state_kernel, (plan,)) or state_kernel
                return
            try:
                entry(plan)
            except TypeError:  # not numba's entry point of this release's form: the dispatcher from now on (as rhs)
                entries[0] = state_kernel
                state_kernel(plan)

        seen = [None]  # the excitation last given to the entry point (checked once per object, as in :meth:`rhs`)

        def run(u):
            entry = entries[1]
            if entry is not None and (u is seen[0] or _plain_vector(u)):
                seen[0] = u
                try:
                    return entry(plan, u)
                except TypeError:  # as in state(): the dispatcher from now on
                    entries[1] = kept_kernel
            result = kept_kernel(plan, u)
            if entry is None and _plain_vector(u):
                seen[0] = u
                entries[1] = _entry_point(kept_kernel, (plan, u))
            return result

        return self._xr, state, run, self._x_full, self.th, self._xr_dot, token, claim

    def after(self, t, ok, lowest):
        """The terms' ``done`` after the compiled right-hand side at ``t`` [s] (the muscles' with their evaluation
        block, the bushings' with the smallest cosine of their middle angles ``lowest``); raises when ``M_r`` was
        not positive definite (``ok`` False): :meth:`after_call`'s function, made once."""
        call = self.__dict__.get("_after")
        if call is None:
            call = self._after = self.after_call()
        call(t, ok, lowest)

    def jacobian(self, t, x, theta_dot, u, mr, jac, prepared, fresh=False, pos=None, points=True):
        """``∂ẋ/∂x`` into ``jac`` at ``(t, x)`` [s], joint rates ``theta_dot`` [rad/s]: the compiled terms'
        partials and the reduced solve in one call (:func:`headneck.dynamics._compiled_jacobian.jacobian_kernel`,
        which says what :attr:`a_th`, :attr:`a_thd`, :attr:`tau_cols` and ``jac`` hold on entry: with ``prepared``
        False the RNEA derivatives (with :meth:`field` applied) are read from the Data bound by :meth:`bind`, with
        ``prepared`` True the caller has set them and the generic contributors' partials); the kinematics of this
        point in the buffers bound by :meth:`bind`; ``u`` the muscles' input (:meth:`excitation`), ``mr`` the
        reduced mass matrix; ``fresh``: the muscles' paths in their buffers are this point's (the compiled
        right-hand side just ran here); ``pos``: each state's row and column in ``jac`` (−1: left out; None: all,
        ``jac`` (n, n)); ``points`` False: the plan's point forces are already this time's (a right-hand side at ``t``
        set them, :meth:`point_forces`). The direct form (``prepared`` False, ``fresh`` True, a float64 ``jac``) runs
        at numba's entry point after its first call, as :meth:`rhs`."""
        if points:
            self.point_forces(t)
        x = x if (x.flags.c_contiguous and x.dtype == np.float64) else np.ascontiguousarray(x, dtype=float)
        if pos is None:
            pos = self._all_states
        direct = (prepared is False and fresh is True and theta_dot is self.thd and mr is self.mr and _plain_matrix(jac)
                  and _plain_vector(x) and _plain_vector(pos, _IP))
        # the direct form: the kernel without the evaluation of a point not fresh (jacobian_kernel_fresh)
        kernel = self.jacobian_fresh if direct else self.jacobian_kernel
        args = (self.plan, x, theta_dot, u, mr, jac, pos) if direct else (self.plan, x, theta_dot, u, mr, jac, prepared,
                                                                         fresh, pos)
        entry = self._jac_entry if direct and (u is self._u_seen_jac or _plain_vector(u)) else None
        ok = None
        if entry is not None:
            self._u_seen_jac = u
            try:
                ok = entry(*args)
            except TypeError:  # as in rhs: the dispatcher from now on
                self._jac_entry = entry = None
        if entry is None:
            ok = kernel(*args)
            if direct and self._u_seen_jac is None and _plain_vector(u):
                self._u_seen_jac = u
                self._jac_entry = _entry_point(kernel, args)
        if not ok:
            raise np.linalg.LinAlgError("the reduced mass matrix is not positive definite (Cholesky)")
        return jac

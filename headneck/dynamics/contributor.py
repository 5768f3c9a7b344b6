"""The force-contributor protocol: what every force (gravity, muscles, bushings, impact, discs,
ligaments, torso motion, or a new one in its own module) provides, and the defaults the system and the
derived outputs fall back on.

A contributor is an object with

``n_states`` : int
    Its own states (a consecutive slice of the state after ``[q, q̇]``).
``__call__(snapshot, own_state) -> (tau_theta, own_state_derivative)``
    The right-hand side form: joint-space generalized force [N m] (n_theta,) (or a scalar 0.0) and
    the derivative of its own states (None without states).
``partials(snapshot, own_state) -> Partials`` (optional)
    Its partial derivatives (:class:`headneck.dynamics.partials.Partials`); without it
    :meth:`headneck.dynamics.HeadNeckSystem.jacobian` differences it numerically.
``loads(snapshot, own_state) -> (body_wrenches, joint_torques)``
    The same force in physical form: (n_bodies, 6) world-frame ``[force; moment about the ground
    origin]`` [N, N m] and (n_theta,) torques inside the joints [N m]; either may be None. Its
    generalized forces must be those of ``__call__``.
``block_loads(block, own_states) -> BlockLoads`` (optional)
    ``loads`` vectorized over a block of output samples (:class:`headneck.dynamics.snapshot.BlockKinematics`),
    with the contributor's own output datasets; without it :func:`per_sample_block_loads` calls
    ``loads`` per sample.
``compiled_term() -> CompiledTerm or None`` (optional)
    Its compiled form for the right-hand side (:mod:`headneck.dynamics.fused`): one of the kinds that
    module's kernel evaluates, with the contributor's arrays; it must give the numbers of ``__call__``.
``breakpoints`` (optional)
    Times [s] where its force is not smooth (the integrator restarts there).
``constant_states(own_state0) -> bool array (n_states,)`` (optional)
    Its own states whose derivative is identically zero for a run from ``own_state0`` (they are taken
    out of the solver's state, :mod:`headneck.dynamics.reduction`); without it none are.
``field(t)`` (optional, uniform fields only)
    A contributor whose generalized force is the gravity term ``−g(θ)`` of a uniform field (gravity,
    the d'Alembert field of a translating torso) states the field [m/s²] (3,) or (n, 3); RNEA applies
    it in the joint reactions, its ``loads`` are ``(None, None)`` (:func:`applied_by_rnea`).
``base_motion(t)`` (optional)
    The ground-frame acceleration [m/s²], velocity [m/s] and displacement [m] of the torso it
    prescribes, each (n, 3); the head's inertial outputs add their sum.

:func:`headneck.simulation.outputs.derived_outputs` only sums what contributors return: no contributor
is singled out by its type.
"""

from __future__ import annotations

import threading
import weakref
from typing import NamedTuple, Optional

import numpy as np

__all__ = ["BlockLoads", "applied_by_rnea", "block_loads", "per_sample_block_loads", "read_only", "breakpoints",
           "declares_own", "reused_block_array"]


class BlockLoads(NamedTuple):
    """One contributor's loads on a block of C samples.

    Attributes
    ----------
    joint_torques : (C, n_theta) [N m] or None
        Torques acting inside the joints (not in the joint reactions).
    body_wrenches : (C, n_bodies, 6) or None
        World-frame ``[force [N]; moment about the ground origin [N m]]`` on each body; it may be an array
        the contributor reuses (:func:`reused_block_array`): read it (never write it) before its next
        ``block_loads`` call.
    datasets : dict or None
        Output datasets of the contributor, name -> ``(array (C, ...), units, attributes)``; the
        arrays of the blocks are concatenated along the samples.
    constants : dict or None
        Output datasets that do not depend on the sample (taken from the first block), same form.
    """

    joint_torques: Optional[np.ndarray] = None
    body_wrenches: Optional[np.ndarray] = None
    datasets: Optional[dict] = None
    constants: Optional[dict] = None


def _defining_class(cls, name):
    return next((k for k in cls.__mro__ if name in vars(k)), None)


def declares_own(contributor, name):
    """True when the class that defines the contributor's ``__call__`` (or one derived from it) defines
    ``name`` (``partials``, ``compiled_term``): a subclass that changes ``__call__`` but not ``name``
    does not inherit a form of other physics."""
    cls = type(contributor)
    call_owner, owner = _defining_class(cls, "__call__"), _defining_class(cls, name)
    return owner is not None and call_owner is not None and issubclass(owner, call_owner)


def applied_by_rnea(contributor):
    """True when the contributor's force is a uniform field's gravity term that RNEA applies itself:
    it states ``field(t)``, and its ``__call__`` and ``loads`` are those of the class that defines
    ``field`` or of one of its bases (a subclass that changes the physics is called like any other
    contributor)."""
    if not callable(getattr(contributor, "field", None)):
        return False
    cls = type(contributor)
    owner = _defining_class(cls, "field")
    return owner is not None and all(issubclass(owner, _defining_class(cls, m)) for m in ("__call__", "loads"))


_REUSED = threading.local()  # per thread: owner -> {key: array} (weakly keyed: no array outlives its owner)


def reused_block_array(owner, key, shape, zero=False):
    """A C-contiguous float array of ``shape`` (its leading axis a view of the kept one's) that ``owner``
    reuses from block to block under ``key`` (one per thread; it holds what its last user left; a new one
    is uninitialized, or zero-filled with ``zero``). For a contributor's body wrenches, which the derived
    outputs read within the block (hand them on as :func:`read_only`): memory newly taken from the system costs a
    page fault per 4 kB on its first touch, measured on the example case (1001 samples, 14 bodies) 164 faults,
    ~0.4 ms, for the impact's fresh (C, n_bodies, 6) array against 0.1 ms for its arithmetic."""
    kept = getattr(_REUSED, "arrays", None)
    if kept is None:
        kept = _REUSED.arrays = weakref.WeakKeyDictionary()
    own = kept.setdefault(owner, {})
    arr = own.get(key)
    if arr is None or arr.shape[0] < shape[0] or arr.shape[1:] != tuple(shape[1:]):
        arr = own[key] = (np.zeros if zero else np.empty)(tuple(shape))
    return arr[:shape[0]]


def read_only(arr):
    """A read-only view of ``arr`` [its unit]: what a contributor hands on of a :func:`reused_block_array`, so that
    no reader can write into the array it reuses (its kept zeros, e.g. the impact's rows of the other bodies)."""
    view = arr.view()
    view.flags.writeable = False
    return view


def per_sample_block_loads(contributor, block, own_states):
    """:class:`BlockLoads` of a contributor without ``block_loads``: its ``loads`` per sample on the
    block's :class:`~headneck.dynamics.snapshot.Snapshot` (no datasets). Its generalized forces are
    then ``Σ_b support_b ⊙ (J_worldᵀ w_b)`` plus the joint torques (the equivalence of ``loads`` and
    ``__call__`` the dynamics tests check for every contributor). A contributor that states no loads at
    a sample (``(None, None)``) must have no generalized forces there (a ValueError says so)."""
    nc = len(block.t)
    tau = np.zeros((nc, block.th.shape[1]))
    w = np.zeros((nc, block.rot.shape[1], 6))
    for c in range(nc):
        snap = block.snapshot(c)
        xs = own_states[c]
        wc, jt = contributor.loads(snap, xs)
        if wc is not None:
            w[c] = wc
        if jt is not None:
            tau[c] = jt
        if wc is None and jt is None and np.any(np.asarray(contributor(snap, xs)[0], float)):
            raise ValueError(
                f"{type(contributor).__name__}.loads states no loads (None, None) but the contributor has "
                "generalized forces: the joint reactions cannot include it; return its body wrenches or "
                "joint torques from loads (only a uniform field's own gravity term is applied by RNEA)")
    return BlockLoads(tau, w, None)


def block_loads(contributor, block, own_states):
    """The contributor's :class:`BlockLoads`: its own ``block_loads`` or :func:`per_sample_block_loads`."""
    own = getattr(contributor, "block_loads", None)
    if own is None:
        return per_sample_block_loads(contributor, block, own_states)
    return own(block, own_states)


def breakpoints(contributors):
    """Every contributor's ``breakpoints`` [s], in order."""
    pts = []
    for c in contributors:
        pts += list(getattr(c, "breakpoints", ()))
    return pts

"""The muscles as a force contributor: activation and fiber states, tendon forces along the paths
[N], their generalized forces [N m].
"""

from __future__ import annotations


import numpy as np

from ..dynamics import kernels
from ..metrics.strain import checked_slack_length
from ..muscles.activation import MIN_ACTIVATION
from ..muscles.evaluation import _evaluation_from_block
from ..dynamics.contributor import BlockLoads, read_only, reused_block_array
from ..dynamics.fused import CompiledTerm
from ..dynamics.partials import LinePaths, Partials, cross, line_geometry
from ..dynamics.snapshot import point_wrenches

__all__ = ['Muscles']


class Muscles:
    """The muscle-tendon units: path geometry from the snapshot, forces and states from a MuscleSet.

    Parameters
    ----------
    model : HeadNeckModel
    muscle_set : headneck.muscles.MuscleSet
    excitation : callable
        ``excitation(t)`` -> (n_muscles,) [-].
    """

    def __init__(self, model, muscle_set, excitation):
        self.model = model
        self.set = muscle_set
        self.excitation = excitation
        self.n = muscle_set.n
        self.compliant = bool(muscle_set.compliant)
        self.n_states = self.n * (2 if self.compliant else 1)
        self._last = None  # see :attr:`last`
        self._last_block = None
        self._constant_of, self._constant_u = None, None  # see :meth:`_kernel_excitation`
        self._blocks = None  # the block outputs' path tables, on first use (:meth:`_block_tables`)
        if not np.array_equal(np.unique(model.segment_muscle), np.arange(self.n)):
            raise ValueError("every muscle needs at least one path segment")
        self._compiled = kernels.available()
        self.paths = LinePaths(model.point_body, model.point_local, model.segment_from, model.segment_to,
                               model.segment_muscle, self.n)
        self._length = np.empty(self.n)
        self._speed = np.empty(self.n)
        self._dl = np.empty((self.n, model.pin_model.nv))
        self._tau = np.empty(model.pin_model.nv)
        self._xdot = np.empty(self.n_states)
        self._fused = self._compiled and muscle_set.compiled_tables() is not None

    def path(self, snap):
        """MTU lengths [m], speeds [m/s] and ∂l/∂θ [m/rad] at the snapshot.

        Compiled (:func:`headneck.dynamics.kernels.path_geometry`) when numba is available, else
        :meth:`path_numpy`; the returned arrays are overwritten by the next call.
        """
        if self._compiled:
            m = self.model
            kernels.path_geometry(snap.rot, snap.org, snap.jac, m.point_body, m.point_local,
                                  m.segment_from, m.segment_to, m.segment_muscle, snap.theta_dot,
                                  self._length, self._dl, self._speed)
            return self._length, self._speed, self._dl
        return self.path_numpy(snap)

    def path_numpy(self, snap):
        """:meth:`path` in numpy (the reference the compiled kernel is tested against): the one line-path
        law, :func:`headneck.dynamics.partials.line_geometry`."""
        geo = self.paths.geometry(snap)
        return geo.length, geo.dl @ snap.theta_dot, geo.dl

    @property
    def last(self):
        """``(evaluation, ∂l/∂θ, l_MT, v_MT)`` of the most recent call (arrays overwritten by the next)."""
        if self._last is None and self._last_block is not None:
            self._last = (_evaluation_from_block(*self._last_block), self._dl, self._length, self._speed)
        return self._last

    def _excitation(self, t):
        """The excitations (n,) [-] at ``t`` [s] (a scalar excitation holds for every muscle)."""
        n = self.n
        u_raw = self.excitation(t)
        if np.ndim(u_raw) == 0:  # one value for every muscle
            u_raw = np.full(n, float(u_raw))
        elif np.shape(u_raw) != (n,):
            raise ValueError(f"the muscle excitation at t = {t:.6g} s has shape {np.shape(u_raw)}; "
                             f"expected ({n},) [-], one value per muscle")
        return u_raw

    def constant_states(self, own_state):
        """Which own states (n_states,) bool keep their values ``own_state`` [-, m] for the whole run
        (:mod:`headneck.dynamics.reduction`): the activations of the muscles whose excitation has no time
        dependence (the excitation's ``constant``: the (n,) values [-] of a one-knot
        :class:`~headneck.io.case_settings.Excitation`; None for a table, a reflex or any other callable),
        whose activation equals that excitation clamped to [MIN_ACTIVATION, 1], and whose family's
        activation rate there is exactly 0.0 [1/s] (Eq. (3) at its fixed point: u and a enter the rate
        only through u − a). The fiber lengths are never constant."""
        n = self.n
        mask = np.zeros(self.n_states, dtype=bool)
        u = getattr(self.excitation, "constant", None)
        if u is None:
            return mask
        u = np.broadcast_to(np.asarray(u, dtype=float), (n,))
        a0 = np.asarray(own_state[:n], dtype=float)
        rate, _ = self.set.activation_rate(u, a0)
        mask[:n] = (a0 == np.clip(u, MIN_ACTIVATION, 1.0)) & (np.asarray(rate, dtype=float) == 0.0)
        return mask

    def compiled_term(self):
        """The ``"millard_muscles"`` form of :meth:`__call__` for the compiled right-hand side
        (:mod:`headneck.dynamics.fused`), or None when the set does not evaluate compiled."""
        if not self._fused:
            return None
        ms, m = self.set, self.model
        return CompiledTerm("millard_muscles", (
            m.point_body, m.point_local, m.segment_from, m.segment_to, m.segment_muscle, *ms.compiled_tables(),
            *ms.compiled_rate_parameters(), self._length, self._dl, self._speed, self._xdot),
            inputs=self._kernel_excitation, done=self._record)

    def _kernel_excitation(self, t):
        """The excitation at ``t`` [s] as the compiled kernels take it (None: the numpy path); an excitation
        without time dependence (its ``constant`` not None) is evaluated once per excitation object."""
        exc = self.excitation
        if exc is self._constant_of:
            return self._constant_u
        u = self.set._as_vector(self._excitation(t))
        if u is not None and getattr(exc, "constant", None) is not None:
            self._constant_of, self._constant_u = exc, u
        return u

    def _record(self, t, block):
        self._last_block, self._last = block, None

    def __call__(self, snap, state):
        n = self.n
        u_raw = self._excitation(snap.t)
        if self._fused:
            # path, muscle set, Eq. (3) and the joint torques in one compiled call
            ms = self.set
            m = self.model
            a = ms._as_vector(state[:n])
            lm = ms._as_vector(state[n:]) if self.compliant else a
            u = ms._as_vector(u_raw)
            if a is not None and lm is not None:
                self._last_block = kernels.muscle_forces(
                    snap.rot, snap.org, snap.jac, m.point_body, m.point_local, m.segment_from, m.segment_to,
                    m.segment_muscle, snap.theta_dot, a, lm, u, ms,
                    self._length, self._dl, self._speed, self._tau, self._xdot)
                self._last = None
                return self._tau, self._xdot
        a = state[:n]
        lm = state[n:] if self.compliant else None
        lmt, vmt, dl = self.path(snap)
        ev = self.set.evaluate(lmt, vmt, a, lm, derivatives=False)
        adot, _ = self.set.activation_rate(u_raw, a)
        tau = -dl.T @ ev.tendon_force
        xdot = np.concatenate([adot, ev.fiber_velocity]) if self.compliant else adot
        self._last, self._last_block = (ev, dl, lmt, vmt), None
        return tau, xdot

    def partials(self, snap, state):
        """Analytic partials: the muscle module's ``d_*`` derivatives through the path's ``∂l/∂θ`` and
        its Hessian (:class:`headneck.dynamics.partials.LinePaths`)."""
        n = self.n
        a = state[:n]
        lm = state[n:] if self.compliant else None
        lmt, vmt, _ = self.path(snap)
        ev = self.set.evaluate(lmt, vmt, a, lm, derivatives=True)
        _, dadot = self.set.activation_rate(self.excitation(snap.t), a)
        tau_th, tau_thd, hv, dl = self.paths.force_partials(
            snap, ev.tendon_force, ev.d_tendon_force_d_mtu_length, ev.d_tendon_force_d_mtu_speed)
        ns = self.n_states
        tau_s = np.empty((dl.shape[1], ns))
        tau_s[:, :n] = -dl.T * ev.d_tendon_force_d_activation
        ia = np.arange(n)
        xth = xthd = None
        if not self.compliant:
            xs = (ia, ia, dadot)
        else:
            tau_s[:, n:] = -dl.T * ev.d_tendon_force_d_fiber_length
            xs = (np.concatenate([ia, ia + n, ia + n]), np.concatenate([ia, ia, ia + n]),
                  np.concatenate([dadot, ev.d_fiber_velocity_d_activation, ev.d_fiber_velocity_d_fiber_length]))
            kv = ev.d_fiber_velocity_d_mtu_speed
            xth = np.zeros((ns, dl.shape[1]))
            xth[n:] = ev.d_fiber_velocity_d_mtu_length[:, None] * dl
            if np.any(kv):
                if hv is None:
                    hv = self.paths.hessian_times(snap, self.paths.geometry(snap), snap.theta_dot)
                xth[n:] += kv[:, None] * hv
                xthd = np.zeros((ns, dl.shape[1]))
                xthd[n:] = kv[:, None] * dl
        return Partials(tau_theta=tau_th, tau_theta_dot=tau_thd, tau_state=tau_s, xdot_theta=xth,
                        xdot_theta_dot=xthd, xdot_state_entries=xs)

    def loads(self, snap, state):
        """Tendon force along each path segment, pulling its two end points toward each other."""
        n = self.n
        lmt, vmt, _ = self.path(snap)
        ev = self.set.evaluate(lmt, vmt, state[:n], state[n:] if self.compliant else None)
        m = self.model
        pb = m.point_body
        geo = line_geometry(snap.rot, snap.org, None, None, pb, m.point_local, m.segment_from, m.segment_to,
                            self.paths._seg_matrix)
        pts = geo.pts
        fseg = ev.tendon_force[m.segment_muscle][:, None] * geo.u
        bodies = np.concatenate([pb[m.segment_from], pb[m.segment_to]])
        points = np.concatenate([pts[m.segment_from], pts[m.segment_to]])
        return point_wrenches(len(snap.rot), bodies, points, np.concatenate([fseg, -fseg])), None

    # ------------------------------------------------------------------ outputs on a block of samples
    def _block_tables(self):
        """The path structure as index arrays and matrices for the block outputs (constant for the
        model; built on first use and kept: a cache that depends on nothing that changes)."""
        if self._blocks is not None:
            return self._blocks
        m = self.model
        tb = _BlockTables()
        pb = np.asarray(m.point_body, dtype=np.intp)
        nb, nseg = len(m.body_names), len(m.segment_from)
        # points ordered by body, so each body's points are one slice
        order = np.argsort(pb, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        tb.pb = pb[order]
        pl = np.asarray(m.point_local, float)[order].T  # (3, n_points)
        bounds = np.searchsorted(tb.pb, np.arange(nb + 1))
        tb.body_points = [(b, slice(bounds[b], bounds[b + 1]), pl[:, bounds[b]:bounds[b + 1], None])
                          for b in range(nb) if bounds[b + 1] > bounds[b]]
        tb.sf = rank[np.asarray(m.segment_from, dtype=np.intp)]
        tb.st = rank[np.asarray(m.segment_to, dtype=np.intp)]
        tb.sm = np.asarray(m.segment_muscle, dtype=np.intp)
        ar = np.arange(nseg)
        tb.seg = np.zeros((self.n, nseg))  # segment lengths -> MTU lengths
        tb.seg[tb.sm, ar] = 1.0
        # tendon force on the bodies: +F u at each segment's from-point, −F u at its to-point
        tb.body_dif = np.zeros((nb, nseg))
        np.add.at(tb.body_dif, (tb.pb[tb.sf], ar), 1.0)
        np.add.at(tb.body_dif, (tb.pb[tb.st], ar), -1.0)
        tb.pl_rows = np.ascontiguousarray(pl.T)  # (n_points, 3), body-sorted
        # [m], for the compiled strains: checked once as each mtu_strain call checks them
        tb.slack = np.ascontiguousarray(checked_slack_length(self.set.slack_length, (self.n,)))
        self._blocks = tb
        return tb

    def block_loads(self, block, own_states):
        """The tendon forces' body wrenches on a block of samples
        (:class:`~headneck.dynamics.contributor.BlockLoads`), with the ``/muscles/...`` datasets.

        Millard2012 sets on the compiled path: one compiled call per block
        (:func:`headneck.dynamics.kernels.muscle_block`, the MTU strains [-] with it; the body wrenches [N; N m]
        in an array reused from block to block, :func:`~headneck.dynamics.contributor.reused_block_array`);
        otherwise :meth:`block_numpy` and :meth:`MuscleSet.mtu_strain`.
        """
        tables = self.set.compiled_tables() if kernels.available() else None
        if tables is None:
            act, lm, ft, lmt, body_w = self.block_numpy(block, own_states)
            strain = self.set.mtu_strain(lmt)
        else:
            from ..muscles._numba import OUTPUT_FIELDS

            tb = self._block_tables()
            nc, n = len(block.t), self.n
            act = np.ascontiguousarray(own_states[:, :n])
            lm_state = np.ascontiguousarray(own_states[:, n:2 * n]) if self.compliant else np.empty((nc, n))
            lmt, vmt, ft, lm, strain = (np.empty((nc, n)) for _ in range(5))
            body_w = reused_block_array(self, "body_wrenches", (nc, tb.body_dif.shape[0], 6))  # every entry written
            kernels.muscle_block(np.ascontiguousarray(block.rot), np.ascontiguousarray(block.org),
                                 np.ascontiguousarray(block.twist), tb.pb, tb.pl_rows, tb.sf, tb.st, tb.sm, act,
                                 lm_state, (*tables, OUTPUT_FIELDS.index("tendon_force"),
                                            OUTPUT_FIELDS.index("fiber_length"), tb.slack), lmt, vmt, ft, lm, body_w,
                                 strain)
            if not np.isfinite(strain.sum()):  # mtu_strain's check: its error for a non-finite length, else its values
                strain = self.set.mtu_strain(lmt)
        names = {"names": list(self.model.muscle_names)}
        datasets = {
            "/muscles/excitation": (self.excitation_at(block.t), "1", names),
            "/muscles/activation": (act, "1", names),
            "/muscles/fiber_length": (lm, "m", names),
            "/muscles/tendon_force": (ft, "N", names),
            "/muscles/mtu_length": (lmt, "m", names),
            "/muscles/mtu_strain": (strain, "1", {
                **names, "slack_length": "see headneck.muscles.mtu_slack_length",
                "slack_length_m": self.set.slack_length}),
        }
        return BlockLoads(None, read_only(body_w), datasets)

    def excitation_at(self, t):
        """The excitations [1] (len(t), n) at the times ``t`` [s] (vectorized when the excitation says so)."""
        t = np.asarray(t, float)
        if getattr(self.excitation, "vectorized", False):
            return np.asarray(self.excitation(t), float).reshape(len(t), self.n)
        return np.array([self.excitation(ti) for ti in t], float).reshape(len(t), self.n)

    def block_numpy(self, block, own_states):
        """The numpy twin of the compiled block (:func:`headneck.dynamics.kernels.muscle_block`):
        component-major arrays ``(3, n_points, C)``, so every operation runs on contiguous
        ``(n_points, C)`` planes and the sums over the path structure (segments into muscles and into
        bodies) are matrix products over the whole block, with ``MuscleSet.evaluate`` per sample.
        Returns ``(a, l_M, F_T, l_MT, body_wrenches)``."""
        tb = self._block_tables()
        rc, oc, vc = block.rot_c, block.org_c, block.twist_c  # (3, 3, n_bodies, C), (3, n_bodies, C), (6, ...)
        nc, n = len(block.t), self.n
        pts = np.empty((3, len(tb.pb), nc))
        vel = np.empty((3, len(tb.pb), nc))
        for b, sl, pl in tb.body_points:  # p = o + R p_local; v_p = v_0 + ω × p (the body's twist)
            r = rc[:, :, b, None, :]
            p = oc[:, b, None, :] + r[:, 0] * pl[0] + r[:, 1] * pl[1] + r[:, 2] * pl[2]
            pts[:, sl] = p
            vel[:, sl] = vc[:3, b, None, :] + cross(vc[3:, b, None, :], p, axis=0)
        p_from, p_to = pts[:, tb.sf], pts[:, tb.st]
        d = p_to - p_from  # (3, n_segments, C)
        seg_len = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        u = d / seg_len
        dv = vel[:, tb.st] - vel[:, tb.sf]
        lmt = np.ascontiguousarray((tb.seg @ seg_len).T)  # (C, n_muscles)
        vmt = np.ascontiguousarray((tb.seg @ (u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2])).T)
        act = own_states[:, :n]
        lm_state = own_states[:, n:2 * n] if self.compliant else None
        ft = np.empty((nc, n))
        lm = np.empty((nc, n))
        mset = self.set
        for c in range(nc):  # the compiled kernel takes one sample's (n,) vectors
            ev = mset.evaluate(lmt[c], vmt[c], act[c], None if lm_state is None else lm_state[c])
            ft[c] = ev.tendon_force
            lm[c] = ev.fiber_length
        fseg = ft.T[tb.sm] * u  # (3, n_segments, C): pulls the from-point toward the to-point
        body_w = np.empty((6, len(tb.body_dif), nc))
        body_w[:3] = tb.body_dif @ fseg
        # moments about the ground origin: p_to × F u = p_from × F u, the pair shares its line of action
        body_w[3:] = tb.body_dif @ cross(p_from, fseg, axis=0)
        return act, lm, ft, lmt, body_w.transpose(2, 1, 0)


class _BlockTables:
    """The path-structure arrays of :meth:`Muscles._block_tables`."""

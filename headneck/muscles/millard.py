"""The Millard2012 family (OpenSim 4.6 ``Millard2012EquilibriumMuscle``; Millard et al. 2013, J Biomech
Eng 135(2):021005, doi:10.1115/1.4023390): the stacked Bézier curves of every muscle, the fiber-velocity
root of the damped model, the evaluation with analytic partial derivatives and the equilibrium, with one
interface (:class:`~headneck.muscles.family.MuscleFamily`). Its compiled twin is
:func:`headneck.muscles._numba.evaluate_millard` (used when :func:`headneck.compiled.enabled`).

The model's rules (pennation, minimum fiber length, damped and undamped equilibria, rigid tendon and the
curve rewrites of OpenSim 4.6) are listed in :mod:`headneck.muscles.mtu`; the curve constants are
:mod:`headneck.muscles.curves.millard2012`'s.

Units: SI (m, s, N, rad); normalized quantities are dimensionless.
"""

from __future__ import annotations

import numpy as np

from ..compiled import enabled
from .activation import first_order_activation_rate
from .curves import millard2012 as _m
from .curves._bezier import BezierCurveSet, _horner, solve_monotone_quintic
from .evaluation import _evaluation_from_block
from .family import (EQUILIBRIUM_MAX_ITERATIONS, EQUILIBRIUM_START_TENDON_STRETCH, MuscleFamily,
                     constant_thickness_pennation, is_pennated, pennation_minimum_fiber_length)
from .parameters import _SIGNIFICANT_REAL, millard_effective_curves

__all__ = ["Millard2012", "as_kernel_vector"]


def _numba_kernels():
    """The compiled kernels module, or None if numba is missing or HEADNECK_NO_NUMBA is set.

    ``HEADNECK_NO_NUMBA=1`` (any value but "", "0") makes muscle sets built afterwards use
    the numpy path only.
    """
    if not enabled():
        return None
    try:
        from . import _numba
    except ImportError:
        return None
    return _numba


def as_kernel_vector(x, n):
    """x as a C-contiguous float64 (n,) array for the compiled kernels; None if its shape is neither ()
    nor (n,) (the numpy path then handles it)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (n,):
        if x.ndim != 0:
            return None
        x = np.full(n, float(x))
    # read-only or strided arrays would make numba compile another specialization
    return x if (x.flags.c_contiguous and x.flags.writeable) else np.array(x, order="C")


class Millard2012(MuscleFamily):
    """The Millard2012 family over n muscles (see :class:`~headneck.muscles.family.MuscleFamily`).

    Parameters
    ----------
    muscles : sequence of Muscle
    compiled : bool or None
        None: the compiled kernels when :func:`headneck.compiled.enabled` (decided again when
        unpickled); False: numpy only.

    Attributes
    ----------
    minimum_activation [-], fiber_damping [-], damped (bool) : numpy.ndarray (n,)
        As used, after OpenSim's rewrites (:func:`~headneck.muscles.millard_effective_curves`).
    effective_curves : list of dict
        :func:`~headneck.muscles.millard_effective_curves` per muscle.
    active_force_length_curves, fiber_force_length_curves, force_velocity_curves,
    tendon_force_length_curves : BezierCurveSet
        The n curves in use, stacked.
    sin_maximum_pennation_angle : numpy.ndarray (n,) [-]
    """

    name = "millard2012"

    def __init__(self, muscles, *, compiled=None):
        super().__init__(muscles)
        eff = [millard_effective_curves(m) for m in self.muscles]
        self.minimum_activation = np.array([e["minimum_activation"] for e in eff])
        self.damped = np.array([e["damped"] for e in eff])
        self.fiber_damping = np.array([e["fiber_damping"] for e in eff])
        self.effective_curves = eff
        # the curves in use (after the rewrites and EM), stacked; short names inside the formulas
        self._afl = self.active_force_length_curves = BezierCurveSet.stack(
            [e["active_force_length"].bezier for e in eff])
        self._fpe = self.fiber_force_length_curves = BezierCurveSet.stack([e["fiber_force_length"].bezier for e in eff])
        self._fv = self.force_velocity_curves = BezierCurveSet.stack([e["force_velocity"].bezier for e in eff])
        self._tfl = self.tendon_force_length_curves = BezierCurveSet.stack(
            [e["tendon_force_length"].bezier for e in eff])
        self._undamped = self.compliant & ~self.damped
        self._fv_inverse = None
        if np.any(self._undamped):
            self._fv_inverse = BezierCurveSet.stack(
                [_m._inverse_of(e["force_velocity_for_inverse"]) for e in eff])
        lo = self.optimal_fiber_length
        self.pennated = is_pennated(self.pennation_angle_at_optimal)
        self.sin_maximum_pennation_angle = np.sin(self.maximum_pennation_angle)
        min_pennated = pennation_minimum_fiber_length(self.parallelogram_height, self.sin_maximum_pennation_angle,
                                                      self.maximum_pennation_angle, lo)
        min_active = np.array([e["active_force_length"].min_norm_active_fiber_length for e in eff]) * lo
        self.minimum_fiber_length = np.maximum(_SIGNIFICANT_REAL, np.maximum(min_active, min_pennated))
        _, cos_min, _ = self._pennation(self.minimum_fiber_length)
        self.minimum_fiber_length_along_tendon = self.minimum_fiber_length * cos_min
        self._fv_ysamp_flat = self._fv.ysamp.reshape(self.n * self._fv.nseg, -1)
        self._compiled = compiled
        self._nb = _numba_kernels() if compiled is not False else None
        self._build_numba_tables()

    def _build_numba_tables(self):
        """Flat tables of the compiled kernels (headneck.muscles._numba), built once."""
        if self._nb is None or hasattr(self, "_nb_tables"):
            return
        params = np.stack([
            self.max_isometric_force, self.optimal_fiber_length, self.tendon_slack_length, self.fiber_damping,
            self.minimum_fiber_length, self.minimum_activation, self.parallelogram_height,
            self.sin_maximum_pennation_angle, self.maximum_pennation_angle, self.pennated.astype(float),
            self.velocity_scale, self.minimum_fiber_length_along_tendon, self._undamped.astype(float),
        ], axis=1)
        sets = (self._afl, self._fpe, self._tfl, self._fv, self._fv_inverse if self._fv_inverse is not None else self._fv)
        self._nb_tables = self._nb.build_tables(sets, params)
        self._nb_rate_params = tuple(np.ascontiguousarray(x, dtype=float) for x in (
            self.activation_time_constant, self.deactivation_time_constant, self.minimum_activation))

    def __getstate__(self):
        # the kernels module does not pickle; the unpickling process decides again
        state = self.__dict__.copy()
        state["_nb"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if self._compiled is not False:
            self._nb = _numba_kernels()
            self._build_numba_tables()

    def compiled_tables(self):
        """``(compliant, any_undamped, coef, breaks, ends, index, params)`` of
        :func:`headneck.muscles._numba.evaluate_millard`, or None when the set evaluates with numpy."""
        if self._nb is None:
            return None
        return (bool(self.compliant), bool(np.any(self._undamped)), *self._nb_tables)

    def compiled_rate_parameters(self):
        """``(tau_A, tau_D, minimum_activation)`` of :func:`headneck.muscles._numba.activation_rate`, or
        None when the set evaluates with numpy."""
        return None if self._nb is None else self._nb_rate_params

    def _pennation(self, fiber_length):
        """(phi, cos phi, d phi / d l_M) for fiber lengths >= the minimum."""
        return constant_thickness_pennation(fiber_length, self.parallelogram_height, self.pennated,
                                            self.sin_maximum_pennation_angle, self.maximum_pennation_angle)

    # -- activation -----------------------------------------------------------------
    def activation_rate(self, excitation, activation):
        """Eq. (3): da/dt [1/s] and d(da/dt)/da [1/s], each (n,), at u and a (n,) [-]."""
        if self._nb is not None:
            u = as_kernel_vector(excitation, self.n)
            a = as_kernel_vector(activation, self.n)
            if u is not None and a is not None:
                out = self._nb.activation_rate(u, a, *self._nb_rate_params)
                return out[0], out[1]
        return self._activation_rate_numpy(excitation, activation)

    def _activation_rate_numpy(self, excitation, activation):
        """:meth:`activation_rate` with numpy only (the reference of the compiled kernel)."""
        return first_order_activation_rate(excitation, activation, self.activation_time_constant,
                                           self.deactivation_time_constant, self.minimum_activation)

    # -- evaluation -----------------------------------------------------------------
    def evaluate(self, mtu_length, mtu_speed, activation, fiber_length=None, *, derivatives=False):
        """See :meth:`headneck.muscles.MuscleSet.evaluate`; compiled when the kernels are on."""
        if self._nb is not None:
            if self.compliant and fiber_length is None:
                raise ValueError("MuscleSet.evaluate: fiber_length is required for compliant tendons")
            lmt = as_kernel_vector(mtu_length, self.n)
            vmt = as_kernel_vector(mtu_speed, self.n)
            a = as_kernel_vector(activation, self.n)
            lm = as_kernel_vector(fiber_length, self.n) if self.compliant else lmt
            if lmt is not None and vmt is not None and a is not None and lm is not None:
                out, clamped = self._nb.evaluate_millard(
                    lmt, vmt, a, lm, self.compliant, bool(np.any(self._undamped)), bool(derivatives),
                    *self._nb_tables)
                return _evaluation_from_block(out, clamped)
        return self._evaluate_numpy(mtu_length, mtu_speed, activation, fiber_length, derivatives=derivatives)

    def _solve_damped_velocity(self, A, beta, c):
        """Root v of A f_V(v) + beta v + c = 0 per muscle; returns (v, f_V, f_V')."""
        fv = self._fv
        n = self.n
        ar = np.arange(n)
        gb = A[:, None] * fv.ybreak + beta[:, None] * fv.xbreak + c[:, None]  # (n, nseg+1)
        v = np.empty(n)
        f = np.empty(n)
        df = np.empty(n)
        left = gb[:, 0] > 0.0
        right = gb[:, -1] < 0.0
        if not (left.any() or right.any()):  # the usual case: every root on the Bezier part
            flat = fv._base + np.count_nonzero(gb[:, 1:-1] <= 0.0, axis=1)
            xc = fv._xcoef_flat.take(flat, axis=0)
            yc = fv._ycoef_flat.take(flat, axis=0)
            Ai = A[:, None]
            bi = beta[:, None]
            gc = Ai * yc + bi * xc
            gc[:, 0] += c
            gs = Ai * self._fv_ysamp_flat.take(flat, axis=0) + bi * fv._xsamp_flat.take(flat, axis=0)
            gs += c[:, None]
            u = solve_monotone_quintic(gc, gs)
            xv, dxdu = _horner(xc, u)
            yv, dydu = _horner(yc, u)
            v, f, df = xv, yv, dydu / dxdu
            nan = np.isnan(gb[:, 0]) | np.isnan(gb[:, -1])  # a NaN coefficient: no root (the solve gives a finite u)
            if nan.any():
                v, f, df = (np.where(nan, np.nan, w) for w in (v, f, df))
            return v, f, df
        inside = ~(left | right)
        for rows, x0, y0, d0 in ((left, fv.x0, fv.y0, fv.dydx0), (right, fv.x1, fv.y1, fv.dydx1)):
            if np.any(rows):  # the root on the linear extension: A (y0 + d0 (v - x0)) + beta v + c = 0
                x0, y0, d0 = x0[rows], y0[rows], d0[rows]
                vl = -(c[rows] + A[rows] * (y0 - d0 * x0)) / (A[rows] * d0 + beta[rows])
                v[rows] = vl
                f[rows] = y0 + d0 * (vl - x0)
                df[rows] = d0
        if np.any(inside):
            r = ar[inside]
            seg = np.count_nonzero(gb[r, 1:-1] <= 0.0, axis=1)
            xc = fv.xcoef[r, seg]
            yc = fv.ycoef[r, seg]
            Ai = A[r][:, None]
            bi = beta[r][:, None]
            gc = Ai * yc + bi * xc
            gc[:, 0] += c[r]
            gs = Ai * fv.ysamp[r, seg] + bi * fv.xsamp[r, seg] + c[r][:, None]
            u = solve_monotone_quintic(gc, gs)
            xv, dxdu = _horner(xc, u)
            yv, dydu = _horner(yc, u)
            v[inside] = xv
            f[inside] = yv
            df[inside] = dydu / dxdu
        nan = np.isnan(gb[:, 0]) | np.isnan(gb[:, -1])  # as above
        v[nan], f[nan], df[nan] = np.nan, np.nan, np.nan
        return v, f, df

    # -- evaluation -----------------------------------------------------------------
    def _evaluate_numpy(self, mtu_length, mtu_speed, activation, fiber_length=None, *,
                        derivatives=False):
        """:meth:`evaluate` with numpy only (the reference of the compiled kernel)."""
        lmt = np.asarray(mtu_length, dtype=float)
        vmt = np.asarray(mtu_speed, dtype=float)
        a, a_free = self._clamped_activation(activation)
        fmax = self.max_isometric_force
        lo = self.optimal_fiber_length
        lts = self.tendon_slack_length
        beta = self.fiber_damping
        lmin = self.minimum_fiber_length
        if self.compliant:
            _, lm, lm_free = self._fiber_length_state(fiber_length, free_at_minimum=True)
        else:
            lm, lm_free = self._rigid_fiber_length(lmt)
        phi, cos, dphi = self._pennation(lm)
        sin = np.sin(phi)
        lmn = lm / lo
        tl = lmt - lm * cos
        tln = tl / lts if self.compliant else np.ones(self.n)
        if self.compliant:
            (fal, dfal), (fpe, dfpe), (fse, dfse) = BezierCurveSet.evaluate_together(
                [(self._afl, lmn), (self._fpe, lmn), (self._tfl, tln)])
            rhs = fse / cos
            A = a * fal
            um = self._undamped
            if not np.any(um):
                v, fv, dfv = self._solve_damped_velocity(A, beta, fpe - rhs)
            else:
                # damped rows: the damped solve with beta > 0; undamped rows: the inverse
                # force-velocity curve at f_V = (f_T / cos - f_PE) / (a f_L)
                beta_solve = np.where(um, 1.0, beta)
                v, fv, dfv = self._solve_damped_velocity(A, beta_solve, fpe - rhs)
                with np.errstate(divide="ignore", invalid="ignore"):
                    fvm = (rhs - fpe) / A
                fvm_u = np.where(um, fvm, 1.0)
                vi, dvi = self._fv_inverse.evaluate(fvm_u, derivative=True)
                fvu, dfvu = self._fv.evaluate(vi, derivative=True)
                v = np.where(um, vi, v)
                fv = np.where(um, fvu, fv)
                dfv = np.where(um, dfvu, dfv)
            clamped = (lm <= lmin) & (v <= 0.0)
            vn = np.where(clamped, 0.0, v)
            fvx = np.where(clamped, 1.0, fv)
            active = np.where(clamped, 0.0, fmax * a * fal * fvx)
            passive = np.where(clamped, 0.0, fmax * (fpe + beta * vn))
            fm = active + passive
            ft = fmax * fse
            res = self._evaluation(
                ft=ft, ft_norm=fse, vn=vn, lm=lm, lmn=lmn, tl=tl, phi=phi, fm=fm, forces=(active, passive), a=a,
                multipliers=(fal, fvx, fpe), clamped=clamped)
            if derivatives:
                tan = sin / cos
                # d(f_T / cos)/d l_M with d l_T / d l_M = -1/cos and d(1/cos)/d l_M = -tan^2/(l_M cos)
                drhs_dlm = -dfse / (lts * cos * cos) - fse * tan * tan / (lm * cos)
                drhs_dlmt = dfse / (lts * cos)
                nz = lm_free & ~clamped
                dv_dlm = np.empty(self.n)
                dv_dlmt = np.empty(self.n)
                dv_da = np.empty(self.n)
                dR_dv = A * dfv + beta
                dR_dlm = (a * dfal * fv + dfpe) / lo - drhs_dlm
                with np.errstate(divide="ignore", invalid="ignore"):
                    dv_dlm[:] = -dR_dlm / dR_dv
                    dv_dlmt[:] = drhs_dlmt / dR_dv
                    dv_da[:] = -(fal * fv) / dR_dv
                if np.any(um):
                    with np.errstate(divide="ignore", invalid="ignore"):
                        dfvm_dlm = (drhs_dlm - dfpe / lo) / A - fvm * dfal / (lo * fal)
                        dv_dlm = np.where(um, dvi * dfvm_dlm, dv_dlm)
                        dv_dlmt = np.where(um, dvi * drhs_dlmt / A, dv_dlmt)
                        dv_da = np.where(um, -dvi * fvm / a, dv_da)
                s = self.velocity_scale
                res.d_fiber_velocity_d_fiber_length = np.where(nz, s * dv_dlm, 0.0)
                res.d_fiber_velocity_d_mtu_length = np.where(clamped, 0.0, s * dv_dlmt)
                res.d_fiber_velocity_d_mtu_speed = np.zeros(self.n)
                res.d_fiber_velocity_d_activation = np.where(clamped | ~a_free, 0.0, s * dv_da)
                res.d_tendon_force_d_fiber_length = np.where(lm_free, -fmax * dfse / (lts * cos), 0.0)
                res.d_tendon_force_d_mtu_length = fmax * dfse / lts
                res.d_tendon_force_d_mtu_speed = np.zeros(self.n)
                res.d_tendon_force_d_activation = np.zeros(self.n)
            return res
        # ---- rigid tendon ----
        (fal, dfal), (fpe, dfpe) = BezierCurveSet.evaluate_together([(self._afl, lmn), (self._fpe, lmn)])
        buckled = tl < lts - _SIGNIFICANT_REAL
        dlm = np.where(buckled, 0.0, vmt * cos)
        vn = dlm / self.velocity_scale
        fv, dfv = self._fv.evaluate(vn, derivative=True)
        fv = np.where(buckled, 1.0, fv)
        dfv = np.where(buckled, 0.0, dfv)
        clamped = (lm <= lmin) & (vn <= 0.0)
        active = fmax * a * fal * fv
        passive = fmax * (fpe + beta * vn)
        fm_raw = active + passive
        neg = fm_raw < 0.0
        passive = np.where(neg, -active, passive)
        fm = np.where(neg, 0.0, fm_raw)
        zero = clamped
        active = np.where(zero, 0.0, active)
        passive = np.where(zero, 0.0, passive)
        fm = np.where(zero, 0.0, fm)
        vn = np.where(clamped, 0.0, vn)
        ft = fm * cos
        res = self._evaluation(
            ft=ft, ft_norm=ft / fmax, vn=vn, lm=lm, lmn=lmn, tl=tl, phi=phi, fm=fm, forces=(active, passive), a=a,
            multipliers=(fal, fv, fpe), clamped=clamped)
        if derivatives:
            on = ~(neg | zero)
            s2_over_l = sin * sin / lm
            dlm_dlmt = np.where(lm_free, cos, 0.0)
            dcos_dlmt = np.where(lm_free, s2_over_l, 0.0)
            dvn_dlmt = np.where(buckled, 0.0, vmt * dcos_dlmt / self.velocity_scale)
            dvn_dvmt = np.where(buckled, 0.0, cos / self.velocity_scale)
            dfm_dv = fmax * (a * fal * dfv + beta)
            dfm_dlmt = fmax * (a * dfal * fv + dfpe) / lo * dlm_dlmt + dfm_dv * dvn_dlmt
            res.d_tendon_force_d_mtu_length = np.where(on, dfm_dlmt * cos + fm * dcos_dlmt, 0.0)
            res.d_tendon_force_d_mtu_speed = np.where(on, dfm_dv * dvn_dvmt * cos, 0.0)
            res.d_tendon_force_d_activation = np.where(on & a_free, fmax * fal * fv * cos, 0.0)
            res.d_tendon_force_d_fiber_length = np.zeros(self.n)
            z = np.zeros(self.n)
            res.d_fiber_velocity_d_fiber_length = z
            res.d_fiber_velocity_d_mtu_length = np.where(clamped, 0.0, self.velocity_scale * dvn_dlmt)
            res.d_fiber_velocity_d_mtu_speed = np.where(clamped, 0.0, self.velocity_scale * dvn_dvmt)
            res.d_fiber_velocity_d_activation = z.copy()
        return res

    # -- equilibrium ----------------------------------------------------------------
    def _compliant_equilibrium(self, ml, dml, ma, return_status):
        """OpenSim 4.6's Millard2012EquilibriumMuscle::computeFiberEquilibrium (Newton on the fiber length,
        static with ``mtu_speed=0``, the velocity-sharing estimate otherwise; see
        :meth:`headneck.muscles.MuscleSet.equilibrium_fiber_length`)."""
        n = self.n
        static = np.abs(dml) < _SIGNIFICANT_REAL
        fiso = self.max_isometric_force
        tol = self._equilibrium_tolerance()
        lo = self.optimal_fiber_length
        lts = self.tendon_slack_length
        vmax = self.max_contraction_velocity
        beta = self.fiber_damping
        lmin = self.minimum_fiber_length
        h = self.parallelogram_height

        def fiber_from(ml_, tl_):
            lat = ml_ - tl_
            lm_ = np.where(lat >= self.minimum_fiber_length_along_tendon, np.sqrt(h * h + lat * lat), lmin)
            return np.maximum(lm_, lmin)

        tl = lts * EQUILIBRIUM_START_TENDON_STRETCH
        lce = fiber_from(ml, tl)
        phi, cos, dphi = self._pennation(lce)
        sin = np.sin(phi)
        tln = tl / lts * np.ones(n)
        lcen = lce / lo
        dtl = np.zeros(n)
        dlce = np.where(static, 0.0, (dml - dtl) * cos)
        dlcen = dlce / (vmax * lo)
        ferr = np.full(n, 10.0)
        it = np.zeros(n, dtype=int)
        minctr = np.zeros(n, dtype=int)
        active = np.ones(n, dtype=bool)
        max_iter = EQUILIBRIUM_MAX_ITERATIONS
        rng = np.random.default_rng(0)
        while True:
            active = (np.abs(ferr) > tol) & (it < max_iter) & (minctr < 10)
            if not np.any(active):
                break
            fal, dfal = self._afl.evaluate(lcen, derivative=True)
            fpe, dfpe = self._fpe.evaluate(lcen, derivative=True)
            fse, dfse = self._tfl.evaluate(tln, derivative=True)
            fv = np.where(static, 1.0, self._fv.evaluate(dlcen))
            fm = fiso * (ma * fal * fv + fpe + beta * dlcen)
            fmat = fm * cos
            ferr_new = fmat - fse * fiso
            ferr = np.where(active, ferr_new, ferr)
            dfm_dlce = fiso * (ma * dfal * fv + dfpe) / lo
            dfmat_dlce = dfm_dlce * cos - fm * sin * dphi
            dfmat_dlceat = dfmat_dlce / (cos - lce * sin * dphi)
            dft_dtl = dfse * fiso / lts
            dft_dlce = dft_dtl * (lce * sin * dphi - cos)
            dferr = dfmat_dlce - dft_dlce
            step = active & (np.abs(ferr) > tol)
            newton = step & (np.abs(dferr) > _SIGNIFICANT_REAL)
            with np.errstate(divide="ignore", invalid="ignore"):
                lce_new = np.where(newton, lce - ferr / dferr, lce)
            perturb = step & ~newton
            if np.any(perturb):
                lce_new = np.where(perturb, lce + 0.5 * rng.uniform(-1, 1, n) * lo, lce_new)
            clamp = step & (((lce_new <= lmin) & (dlcen <= 0.0)) | (lce_new < lmin))
            minctr = minctr + clamp
            lce_new = np.where(clamp, lmin, lce_new)
            lce = np.where(step, lce_new, lce)
            phi, cos, dphi_new = self._pennation(lce)
            sin = np.sin(phi)
            tl = ml - lce * cos
            lcen = lce / lo
            tln = tl / lts
            ke_ok = (np.abs(dfmat_dlceat + dft_dtl) > _SIGNIFICANT_REAL) & (tln > 1.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                ke = (dfmat_dlceat * dft_dtl) / (dfmat_dlceat + dft_dtl)
                dtl_share = np.where(ke_ok, ke * dml / dft_dtl, dml)
            dlce_new = (dml - dtl_share) * cos
            upd_v = step & ~static
            dlce = np.where(upd_v, dlce_new, dlce)
            dlcen = dlce / (vmax * lo)
            dphi = dphi_new
            it = it + active
        converged = np.abs(ferr) < tol
        status = np.where(converged, 0, np.where(it < max_iter, 1, 2))
        out = np.where(status == 0, lce, np.where(status == 1, lmin, lo))
        out = np.maximum(out, lmin)
        return (out, status) if return_status else out

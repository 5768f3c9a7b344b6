"""Segmented quintic Bézier curves, evaluated on numpy arrays.

This is the machinery behind the Millard2012 muscle curves (Millard et al. 2013,
J Biomech Eng 135(2):021005, doi:10.1115/1.4023390), written from the paper and from the
documented behaviour of OpenSim 4.6 (``SegmentedQuinticBezierToolkit``,
``SmoothSegmentedFunction``):

* a curve is a chain of C2-continuous quintic Bézier "corner" segments; segment *k* has
  six control points ``(X[k, i], Y[k, i])`` and is the parametric curve
  ``x(u) = sum_i X[k, i] B_i(u)``, ``y(u) = sum_i Y[k, i] B_i(u)``, ``u`` in [0, 1],
  with ``B_i`` the Bernstein polynomials of degree 5;
* to evaluate ``y(x)`` the segment containing ``x`` is found (a value equal to an interior
  breakpoint belongs to the right-hand segment, as in OpenSim) and ``x(u) = x`` is solved for
  ``u``. OpenSim 4.6 starts from a cubic-spline approximation of ``u(x)`` and runs Newton to
  ``|x(u) - x| <= 100 eps``; here a bracketed Newton iteration (bisection fallback) starting
  from a quintic Hermite interpolant of ``u(x)`` between sampled points reaches the same root to
  machine precision, so values agree with OpenSim's to ~1e-14;
* outside ``[x0, x1]`` the curve is extended linearly with the end slopes.

:class:`BezierCurveSet` stacks *n* curves with the same number of segments so that one call
evaluates curve ``rows[j]`` at ``x[j]`` for all ``j`` without Python loops (the muscle set's
hot path).
"""

from __future__ import annotations

from math import comb

import numpy as np

#: Power-basis matrix of the degree-5 Bernstein basis: ``coeffs = BERNSTEIN_TO_POWER @ points``
#: gives ``x(u) = sum_k coeffs[k] u**k``.
BERNSTEIN_TO_POWER = np.array(
    [
        [comb(5, i) * comb(5 - i, k - i) * (-1.0) ** (k - i) if k >= i else 0.0 for i in range(6)]
        for k in range(6)
    ]
)

_SAMPLES = 33  # samples per segment for the initial bracket of u(x)
_U_SAMPLES = np.linspace(0.0, 1.0, _SAMPLES)
_U_POWERS = _U_SAMPLES[:, None] ** np.arange(6)[None, :]  # (K, 6)


def corner_control_points(x0, y0, dydx0, x1, y1, dydx1, curviness):
    """Control points of one quintic Bézier corner (Millard et al. 2013, Appendix).

    The corner joins ``(x0, y0)`` with slope ``dydx0`` to ``(x1, y1)`` with slope ``dydx1``.
    The two tangent lines meet at ``(xC, yC)``; the inner control points sit at the fraction
    ``curviness`` of the way from each end point towards ``(xC, yC)``, each repeated twice
    (which makes the joint between consecutive corners C2).

    Parameters
    ----------
    x0, y0 : float
        Start point [curve units].
    dydx0 : float
        Slope at the start point [-].
    x1, y1 : float
        End point [curve units].
    dydx1 : float
        Slope at the end point [-].
    curviness : float
        Scaled curviness in [0, 1] [-] (the muscle curves pass ``0.1 + 0.8 c``).

    Returns
    -------
    xpts, ypts : numpy.ndarray
        The six control points' abscissae and ordinates [curve units].

    Raises
    ------
    ValueError
        If ``curviness`` is outside [0, 1] or the end points and slopes do not form a
        C-shaped corner.
    """
    if not 0.0 <= curviness <= 1.0:
        raise ValueError(f"curviness must be in [0, 1]; got {curviness!r}")
    root_eps = np.sqrt(np.finfo(float).eps)
    if abs(dydx0 - dydx1) > root_eps:
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = 0.5 * (x1 + x0)
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    c = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (c > a and c > b):
        raise ValueError(
            "the end points and slopes do not form a C-shaped corner: "
            f"({x0!r}, {y0!r}, slope {dydx0!r}) to ({x1!r}, {y1!r}, slope {dydx1!r})"
        )
    x0m = x0 + curviness * (xc - x0)
    y0m = y0 + curviness * (yc - y0)
    x1m = x1 + curviness * (xc - x1)
    y1m = y1 + curviness * (yc - y1)
    return (
        np.array([x0, x0m, x0m, x1m, x1m, x1], dtype=float),
        np.array([y0, y0m, y0m, y1m, y1m, y1], dtype=float),
    )


def _horner(coeffs, u):
    """Polynomial value and first derivative in u (coeffs (..., 6), power basis)."""
    c0, c1, c2, c3, c4, c5 = (coeffs[..., k] for k in range(6))
    p = ((((c5 * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
    dp = (((5.0 * c5 * u + 4.0 * c4) * u + 3.0 * c3) * u + 2.0 * c2) * u + c1
    return p, dp


def _slopes(coeffs, u):
    """First and second u-derivatives of the quintics (coeffs (..., 6), power basis) at u."""
    c1, c2, c3, c4, c5 = (coeffs[..., k] for k in range(1, 6))
    d1 = ((((5.0 * c5) * u + 4.0 * c4) * u + 3.0 * c3) * u + 2.0 * c2) * u + c1
    d2 = (((20.0 * c5) * u + 12.0 * c4) * u + 6.0 * c3) * u + 2.0 * c2
    return d1, d2


def hermite_start(coeffs, j, g_lo, g_hi):
    """Newton start and bracket of each row from its bracketing sample pair ``j`` (vectorized).

    The bracket is ``[u_j, u_j+1]``. The start is the quintic Hermite interpolant of the inverse
    ``u(g)`` through the two samples (values ``u_j``, ``u_j+1``, slopes ``1 / g'``, curvatures
    ``-g'' / g'^3``, the derivatives from the coefficients) at ``g = 0``: error O(h^6) for the sample
    step h = 1/32 (on the HYOID curves at the states of an impact case: median 6e-11, 99.9 % below the
    Newton tolerance 1e-8, against a median of 6e-5 for the linear interpolation it replaces), so the
    bracketed Newton iteration almost always stops after its first step. Where that value is not finite
    or leaves the bracket, or the pair does not increase, the start is the linear interpolation (clipped
    to the bracket).

    Parameters
    ----------
    coeffs : numpy.ndarray
        Power-basis coefficients of g, shape (m, 6) [-].
    j : numpy.ndarray of int
        Bracketing sample pair of each row, 0 .. K-2 [-].
    g_lo, g_hi : numpy.ndarray
        ``g`` at samples ``j`` and ``j + 1`` [-].

    Returns
    -------
    u, lo, hi : numpy.ndarray
        Start and bracket [-].
    """
    lo = _U_SAMPLES[j]
    hi = _U_SAMPLES[j + 1]
    hs = hi - lo
    den = g_hi - g_lo
    d1_lo, d2_lo = _slopes(coeffs, lo)
    d1_hi, d2_hi = _slopes(coeffs, hi)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.clip(np.where(den > 0.0, -g_lo / den, 0.5), 0.0, 1.0)
        s = 1.0 - t
        q0 = 1.0 / d1_lo
        q1 = 1.0 / d1_hi
        w = den * (t * s)
        uh = (lo + hs * (t * t * t * (10.0 + t * (6.0 * t - 15.0)))
              + w * (q0 * s * s * (1.0 + 3.0 * t) - q1 * t * t * (4.0 - 3.0 * t))
              - 0.5 * w * w * (s * d2_lo * q0 * q0 * q0 + t * d2_hi * q1 * q1 * q1))
    ok = (den > 0.0) & (uh >= lo) & (uh <= hi)
    return np.where(ok, uh, lo + t * hs), lo, hi


def solve_monotone_quintic(coeffs, samples, tol=1e-8, max_iter=60):
    """Root in [0, 1] of increasing quintics, one per row, by bracketed Newton.

    Starts from :func:`hermite_start` inside the bracketing pair of samples; Newton steps that
    leave the bracket are replaced by bisection. Each row stops after its first pure Newton step
    no larger than ``tol`` (with quadratic convergence the error left is of order tol^2 times the
    curvature ratio, ~1e-16, machine precision, for the muscle curves), or when an iterate repeats
    exactly (a root at a collapsed bracket, e.g. an abscissa clamped to a curve end, where the
    bisection stays in place), else after ``max_iter`` sweeps.

    Parameters
    ----------
    coeffs : numpy.ndarray
        Power-basis coefficients, shape (m, 6) [-]; row ``j`` is ``g_j(u)``.
    samples : numpy.ndarray
        ``g_j`` at the ``_SAMPLES`` equispaced ``u`` in [0, 1], shape (m, K) [-]; the first
        must be <= 0 and the last >= 0.
    tol : float
        Step size on ``u`` that ends a row's iteration [-].
    max_iter : int
        Iteration cap [-].

    Returns
    -------
    numpy.ndarray
        ``u`` with ``g_j(u) = 0``, shape (m,) [-].
    """
    m = coeffs.shape[0]
    if m == 0:
        return np.zeros(0)
    j = np.count_nonzero(samples[:, 1:-1] <= 0.0, axis=1)  # bracket index in 0..K-2
    rows = np.arange(m)
    u, lo, hi = hermite_start(coeffs, j, samples[rows, j], samples[rows, j + 1])
    out = np.empty(m)
    c = coeffs.T
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(max_iter):  # the rows still iterating: rows, u, lo, hi, c
            c0, c1, c2, c3, c4, c5 = c
            g = ((((c5 * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
            dg = ((((5.0 * c5) * u + 4.0 * c4) * u + 3.0 * c3) * u + 2.0 * c2) * u + c1
            neg = g < 0.0
            lo = np.where(neg, u, lo)
            hi = np.where(neg, hi, u)
            un = u - g / dg
            bad = ~((un >= lo) & (un <= hi))  # also NaN / inf from dg == 0
            un = np.where(bad, 0.5 * (lo + hi), un)
            done = ((np.abs(un - u) <= tol) & ~bad) | (un == u)
            u = un
            if done.all():  # usually after the first step
                break
            if done.any():
                out[rows[done]] = u[done]
                keep = ~done
                rows, u, lo, hi, c = rows[keep], u[keep], lo[keep], hi[keep], c[:, keep]
    out[rows] = u  # the rows done last (rows at the cap: their last iterate)
    return out


class BezierCurveSet:
    """*n* segmented quintic Bézier curves with the same segment count, evaluated together.

    Parameters
    ----------
    xpts, ypts : array_like
        Control points, shape (n, nseg, 6) (or (nseg, 6) for one curve) [curve units].
        Abscissae must increase along each curve.
    dydx_left, dydx_right : array_like
        Slopes of the linear extrapolation left of the first and right of the last control
        point, shape (n,) [-].
    """

    def __init__(self, xpts, ypts, dydx_left, dydx_right):
        xpts = np.asarray(xpts, dtype=float)
        ypts = np.asarray(ypts, dtype=float)
        if xpts.ndim == 2:
            xpts = xpts[None]
            ypts = ypts[None]
        self.n, self.nseg, _ = xpts.shape
        self.xpts = xpts
        self.ypts = ypts
        self.xcoef = xpts @ BERNSTEIN_TO_POWER.T  # (n, nseg, 6)
        self.ycoef = ypts @ BERNSTEIN_TO_POWER.T
        # breakpoints of x and y along the curve, (n, nseg + 1)
        self.xbreak = np.concatenate([xpts[:, :, 0], xpts[:, -1:, 5]], axis=1)
        self.ybreak = np.concatenate([ypts[:, :, 0], ypts[:, -1:, 5]], axis=1)
        self.x0 = self.xbreak[:, 0]
        self.x1 = self.xbreak[:, -1]
        self.y0 = self.ybreak[:, 0]
        self.y1 = self.ybreak[:, -1]
        self.dydx0 = np.broadcast_to(np.asarray(dydx_left, dtype=float), (self.n,)).copy()
        self.dydx1 = np.broadcast_to(np.asarray(dydx_right, dtype=float), (self.n,)).copy()
        # samples of x(u), y(u) on each segment, (n, nseg, K)
        self.xsamp = np.einsum("kp,nsp->nsk", _U_POWERS, self.xcoef)
        self.ysamp = np.einsum("kp,nsp->nsk", _U_POWERS, self.ycoef)
        self._ar = np.arange(self.n)
        self._base = self._ar * self.nseg
        self._xcoef_flat = self.xcoef.reshape(self.n * self.nseg, 6)
        self._ycoef_flat = self.ycoef.reshape(self.n * self.nseg, 6)
        self._xsamp_flat = self.xsamp.reshape(self.n * self.nseg, -1)

    @classmethod
    def stack(cls, curves):
        """Stack single :class:`BezierCurveSet` objects (n = 1 each) into one set."""
        return cls(
            np.concatenate([c.xpts for c in curves]),
            np.concatenate([c.ypts for c in curves]),
            np.concatenate([c.dydx0 for c in curves]),
            np.concatenate([c.dydx1 for c in curves]),
        )

    def _rows(self, x, rows):
        if rows is None:
            if self.n != 1 and x.shape[-1:] != (self.n,):
                raise ValueError(f"x must end in a dimension of {self.n}; got shape {x.shape}")
            rows = np.zeros(x.shape, dtype=int) if self.n == 1 else np.broadcast_to(self._ar, x.shape)
        return rows

    def _prepare(self, x, rows):
        x = np.asarray(x, dtype=float)
        xf = x.ravel()
        if rows is None and self.n > 1 and x.shape == (self.n,):
            # one abscissa per curve, in order (the muscle set's case): no gathers
            x0, x1 = self.x0, self.x1
            xi = np.minimum(np.maximum(xf, x0), x1)
            seg = np.count_nonzero(self.xbreak[:, 1:-1] <= xi[:, None], axis=1)
            flat = self._base + seg
            rows = self._ar
        else:
            rows = np.asarray(self._rows(x, rows)).ravel()
            x0 = self.x0[rows]
            x1 = self.x1[rows]
            xi = np.minimum(np.maximum(xf, x0), x1)
            seg = np.count_nonzero(self.xbreak[rows, 1:-1] <= xi[:, None], axis=1)
            flat = rows * self.nseg + seg
        xc = self._xcoef_flat.take(flat, axis=0)
        g = xc.copy()
        g[:, 0] -= xi
        samples = self._xsamp_flat.take(flat, axis=0)
        samples -= xi[:, None]
        return x.shape, rows, xf, x0, x1, flat, xc, g, samples

    def _finish(self, prep, u):
        shape, rows, xf, x0, x1, flat, xc, _, _ = prep
        y, dydu = _horner(self._ycoef_flat.take(flat, axis=0), u)
        _, dxdu = _horner(xc, u)
        dy = dydu / dxdu
        left = xf < x0
        right = xf > x1
        if left.any() or right.any():
            y0, y1, d0, d1 = self.y0[rows], self.y1[rows], self.dydx0[rows], self.dydx1[rows]
            y = np.where(left, y0 + d0 * (xf - x0), np.where(right, y1 + d1 * (xf - x1), y))
            dy = np.where(left, d0, np.where(right, d1, dy))
        nan = np.isnan(xf)  # a NaN abscissa: NaN, not the finite u the bracketed solve returns for it
        if nan.any():
            y, dy = np.where(nan, np.nan, y), np.where(nan, np.nan, dy)
        return y.reshape(shape), dy.reshape(shape)

    @staticmethod
    def evaluate_together(pairs):
        """Values and slopes of several curve sets at once (one Bézier solve for all).

        Parameters
        ----------
        pairs : sequence of (BezierCurveSet, x)
            Each set with its abscissae (as for :meth:`evaluate` without ``rows``).

        Returns
        -------
        list of (y, dydx)
            One pair of arrays per input pair.
        """
        preps = [c._prepare(x, None) for c, x in pairs]
        u = solve_monotone_quintic(np.concatenate([p[7] for p in preps]),
                                   np.concatenate([p[8] for p in preps]))
        out = []
        start = 0
        for (c, _), p in zip(pairs, preps):
            m = p[7].shape[0]
            out.append(c._finish(p, u[start:start + m]))
            start += m
        return out

    def evaluate(self, x, derivative=False, rows=None):
        """Curve values (and slopes) at ``x``.

        Parameters
        ----------
        x : array_like
            Abscissae [curve units]; any shape for a single curve, last axis of length n
            for a set (or give ``rows``).
        derivative : bool
            Also return dy/dx.
        rows : array_like of int, optional
            Which curve each element of ``x`` uses.

        Returns
        -------
        y : numpy.ndarray
            Values, shape of ``x`` [curve units].
        dydx : numpy.ndarray
            Slopes, only if ``derivative`` [-].
        """
        prep = self._prepare(x, rows)
        y, dy = self._finish(prep, solve_monotone_quintic(prep[7], prep[8]))
        if derivative:
            return y, dy
        return y

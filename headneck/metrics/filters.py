"""SAE J211-1 channel frequency class (CFC) filters for impact-test data.

SAE J211-1 (Rev. 2007/2014), Appendix C, specifies a second-order Butterworth low-pass
section, designed by the bilinear transform with a pre-warped cut-off, run once forward and
once backward over the data: a 4-pole, phaseless filter. With T the sample period [s]::

    ωd = 2π · CFC · 2.0775
    ωa = sin(ωd T/2) / cos(ωd T/2)
    a0 = ωa² / (1 + √2 ωa + ωa²),  a1 = 2 a0,  a2 = a0
    b1 = −2 (ωa² − 1) / (1 + √2 ωa + ωa²)
    b2 = (−1 + √2 ωa − ωa²) / (1 + √2 ωa + ωa²)
    Y[t] = a0 X[t] + a1 X[t−1] + a2 X[t−2] + b1 Y[t−1] + b2 Y[t−2]

so each pass has its −3 dB point at 2.0775·CFC Hz and the two passes together −0.45 dB at
CFC (inside the CFC corridor). This is the digital Butterworth that
``scipy.signal.butter(2, 2.0775 * CFC, fs=fs)`` designs (b = [a0, a1, a2],
a = [1, −b1, −b2]); the tests check both.

End treatment (what :func:`cfc_filter` does, exactly): the standard asks for data before
and after the event so that the recursive filter has settled; when the record does not
contain it, the record is extended at each end. We extend by an inverted mirror image
(point reflection about the end sample, x[−k] = 2 x[0] − x[k], and likewise at the end).
Its default length is the longer of 10 ms (the minimum J211-1 recommends) and 14 time
constants of the section's poles, τ = 1/(ζ ω_c) with ζ = 1/√2 and ω_c = 2π·2.0775·CFC, so
the start-up transient has decayed by e^−14 < 1e-6 before the data begin (this matters for
CFC 60, τ = 1.8 ms); it is capped at n − 1 samples. Point reflection keeps the value and
slope continuous at the ends, so a record starting on a ramp is not bent. Each pass starts
from the filter's steady state at its first (padded) input value; the pads are run through
both passes and then discarded.

Only the classes J211-1 names for head and neck channels are accepted: 60, 180, 600, 1000.

References
----------
SAE J211-1 (2014) Instrumentation for Impact Test — Part 1 — Electronic Instrumentation,
Appendix C (a digital filter for CFC classes). ISO 6487:2015 gives the same filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compiled import lazy_kernel
from ._validation import as_signal, positive_scalar

__all__ = ["CFC_CLASSES", "J211Coefficients", "cfc_coefficients", "cfc_filter", "default_pad_time"]

#: Channel frequency classes supported [Hz].
CFC_CLASSES = (60, 180, 600, 1000)
#: Ratio of a single pass's −3 dB frequency to the CFC (J211-1 Appendix C).
_CUTOFF_RATIO = 2.0775
#: Minimum end extension [s] (J211-1 recommends at least 10 ms).
MIN_PAD_TIME = 0.010
#: Number of pole time constants the end extension spans at least.
_SETTLING_TIME_CONSTANTS = 14.0


def default_pad_time(cfc) -> float:
    """Default end extension [s]: max(10 ms, 14/(ζ ω_c)), ζ = 1/√2, ω_c = 2π·2.0775·CFC [rad/s]."""
    c = _check_cfc(cfc)
    tau = 1.0 / (np.sqrt(0.5) * 2.0 * np.pi * _CUTOFF_RATIO * c)
    return max(MIN_PAD_TIME, _SETTLING_TIME_CONSTANTS * tau)


@dataclass(frozen=True)
class J211Coefficients:
    """Coefficients of the J211-1 second-order section, named as in the standard.

    Attributes
    ----------
    a0, a1, a2 : float
        Feed-forward coefficients [-].
    b1, b2 : float
        Feedback coefficients [-] (the standard's sign: Y[t] = ... + b1 Y[t−1] + b2 Y[t−2]).
    """

    a0: float
    a1: float
    a2: float
    b1: float
    b2: float

    def as_ba(self):
        """(b, a) in the ``scipy.signal.lfilter`` convention: a = [1, −b1, −b2]."""
        return (np.array([self.a0, self.a1, self.a2]), np.array([1.0, -self.b1, -self.b2]))


def _check_cfc(cfc):
    if cfc not in CFC_CLASSES or isinstance(cfc, bool):
        raise ValueError(f"cfc must be one of {CFC_CLASSES} (SAE J211-1 channel classes) [Hz]; got {cfc!r}")
    return float(cfc)


def cfc_coefficients(cfc, fs: float) -> J211Coefficients:
    """Second-order section coefficients of SAE J211-1 Appendix C.

    Parameters
    ----------
    cfc : int
        Channel frequency class [Hz]: 60, 180, 600 or 1000.
    fs : float
        Sampling frequency [Hz]; must exceed 2 × 2.0775 × CFC.

    Returns
    -------
    J211Coefficients
        a0, a1, a2, b1, b2 [-].
    """
    c = _check_cfc(cfc)
    fs = positive_scalar(fs, "fs")
    if fs <= 2.0 * _CUTOFF_RATIO * c:
        raise ValueError(f"fs must exceed 2 x 2.0775 x CFC = {2 * _CUTOFF_RATIO * c:g} Hz for CFC {cfc}; "
                         f"got {fs!r}")
    T = 1.0 / fs
    wd = 2.0 * np.pi * c * _CUTOFF_RATIO
    wa = np.sin(wd * T / 2.0) / np.cos(wd * T / 2.0)
    den = 1.0 + np.sqrt(2.0) * wa + wa * wa
    a0 = wa * wa / den
    return J211Coefficients(a0=a0, a1=2.0 * a0, a2=a0, b1=-2.0 * (wa * wa - 1.0) / den,
                            b2=(-1.0 + np.sqrt(2.0) * wa - wa * wa) / den)


def _biquad_zi(b, a):
    """``scipy.signal.lfilter_zi(b, a)`` of a second-order section with ``a[0] == 1``, by the same
    arithmetic (``I − companion(a)ᵀ`` solved for ``b[1:] − a[1:] b[0]``): the steady state of a unit
    step [-]."""
    companion = np.array([[-a[1] / 1.0, -a[2] / 1.0], [1.0, 0.0]])  # scipy.linalg.companion(a)
    return np.linalg.solve(np.eye(2) - companion.T, b[1:] - a[1:] * b[0])


def _biquad(b, a, x, zi):
    """``scipy.signal.lfilter(b, a, x, axis=0, zi=zi)[0]`` of a second-order section with
    ``a[0] == 1``: SciPy's transposed direct form II recursion, operation for operation (so the same
    numbers), column by column; ``x`` (n, k) [any unit], ``zi`` (2, k). Here rather than SciPy's
    because ``import scipy.signal`` (which imports scipy.stats) costs ~1 s, several times a short
    case's whole run, and every summary filters NIC. With the compiled kernels on, the same recursion
    compiled (:func:`biquad_kernel`, the same numbers bit for bit; ~2.7 ms of a study case's criteria in
    Python); this Python loop is its twin."""
    b0, b1, b2 = (float(v) for v in b)
    a1, a2 = float(a[1]), float(a[2])
    kernel = biquad_kernel()
    if kernel is not None:
        y = np.empty((x.shape[0], x.shape[1]))
        kernel(b0, b1, b2, a1, a2, np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(zi, dtype=float), y)
        return y
    return _biquad_python(b0, b1, b2, a1, a2, x, zi)


def _biquad_source(b0, b1, b2, a1, a2, x, zi, y):
    """The recursion of :func:`_biquad_python` compiled (numba, :func:`biquad_kernel`) into ``y``."""
    for k in range(x.shape[1]):
        z0, z1 = zi[0, k], zi[1, k]
        for i in range(x.shape[0]):
            xn = x[i, k]
            yn = z0 + b0 * xn
            z0 = z1 + xn * b1 - yn * a1
            z1 = xn * b2 - yn * a2
            y[i, k] = yn


def biquad_kernel():
    """The compiled :func:`_biquad` recursion (:func:`_biquad_source`), or None without numba."""
    return lazy_kernel(_biquad_source, globals())


def _biquad_python(b0, b1, b2, a1, a2, x, zi):
    """:func:`_biquad`'s recursion in Python (the twin of :func:`biquad_kernel`)."""
    y = np.empty_like(x)
    for k in range(x.shape[1]):
        z0, z1 = float(zi[0, k]), float(zi[1, k])
        out = []
        for xn in x[:, k].tolist():
            yn = z0 + b0 * xn
            z0 = z1 + xn * b1 - yn * a1
            z1 = xn * b2 - yn * a2
            out.append(yn)
        y[:, k] = out
    return y


def cfc_filter(x, fs: float, cfc, *, pad_time: float | None = None) -> np.ndarray:
    """Filter a channel with the SAE J211-1 phaseless CFC filter.

    Parameters
    ----------
    x : array_like, shape (n,) or (n, k)
        Uniformly sampled data [any unit], time along axis 0 (each column filtered alone).
    fs : float
        Sampling frequency [Hz].
    cfc : int
        Channel frequency class [Hz]: 60, 180, 600 or 1000 (J211-1 recommends 1000 for head
        acceleration, 600 for neck forces and moments).
    pad_time : float, optional
        Length of the inverted-mirror extension at each end [s]; default
        :func:`default_pad_time` (max of 10 ms and 14 pole time constants). Capped at n − 1
        samples.

    Returns
    -------
    ndarray, same shape as `x`
        Filtered data [unit of `x`].
    """
    coeffs = cfc_coefficients(cfc, fs)
    arr = np.asarray(x, dtype=float)
    if arr.ndim not in (1, 2):
        raise ValueError(f"x must be a 1-D array (n,) or a 2-D array (n, k); got shape {arr.shape}")
    for col in (arr.reshape(arr.shape[0], -1).T if arr.size else [arr]):
        as_signal(col, "x", components="forbid", min_samples=2)
    pad_time = default_pad_time(cfc) if pad_time is None else positive_scalar(pad_time, "pad_time",
                                                                               allow_zero=True)
    n = arr.shape[0]
    pad = min(max(int(round(pad_time * float(fs))), 0), n - 1)
    b, a = coeffs.as_ba()
    zi = _biquad_zi(b, a)
    data = arr.reshape(n, -1)
    if pad:
        head = 2.0 * data[:1] - data[pad:0:-1]
        tail = 2.0 * data[-1:] - data[-2:-pad - 2:-1]
        data = np.concatenate((head, data, tail), axis=0)
    zshape = (2, 1)
    y = _biquad(b, a, data, zi.reshape(zshape) * data[:1])
    y = y[::-1]
    y = _biquad(b, a, y, zi.reshape(zshape) * y[:1])
    y = y[::-1]
    if pad:
        y = y[pad:pad + n]
    return y.reshape(arr.shape)

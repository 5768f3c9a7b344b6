"""Impact force pulses applied at a point fixed on the skull along a direction fixed in ground.

A pulse is a force magnitude F(t) [N]; an :class:`Impact` pairs it with an application point in
the skull frame [m] and a unit direction in ground, so that the force on the skull is
``F(t) * direction`` [N] in ground. The dynamics turn it into generalized forces ``J(q)^T F``.

Pulse shapes (all zero outside ``[onset, onset + duration]``, with ``s = (t - onset) / duration``):

=============  ====================================================  ==========================
shape          F(t) on the pulse                                     non-smooth at
=============  ====================================================  ==========================
``half-sine``  ``F_peak sin(pi s)``                                  onset, end (slope jumps)
``haversine``  ``F_peak sin^2(pi s) = F_peak (1 - cos 2 pi s) / 2``  onset, end (curvature)
``triangle``   linear up to ``F_peak`` at ``s = peak_fraction``,     onset, peak, end
               linear down to 0
``table``      linear interpolation of (time, force) knots,          every knot
               table time 0 at ``onset``
=============  ====================================================  ==========================

The paper's three impact types (LVI, IVI, HVI) are presets in ``data/impacts/types.toml`` and
its seven locations (AC, AE, PC, PE, LC, PLE, ALE) in ``data/impacts/locations.toml``, each with
the geometry that justifies it; see :func:`load_impact_types` and :func:`load_locations`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import HeadneckError
from ..paths import read_text

__all__ = ['PULSE_SHAPES', 'half_sine', 'haversine', 'triangle', 'tabulated', 'read_force_table', 'read_numeric_table', 'Pulse', 'Impact']


#: Pulse shape names accepted by :class:`Pulse` and the case file.
PULSE_SHAPES = ("half-sine", "haversine", "triangle", "table")


# --------------------------------------------------------------------------------------------
# Pure pulse functions
# --------------------------------------------------------------------------------------------


def _check_pulse_parameters(onset, duration, peak_force):
    for name, value in (("onset", onset), ("duration", duration), ("peak_force", peak_force)):
        if not np.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if duration <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if peak_force <= 0:
        raise ValueError(f"peak_force must be > 0 N, got {peak_force!r}")


def _scalar_pulse(shape, t, onset, duration, peak_force, peak_fraction):
    """Scalar version of the analytic shapes (no numpy overhead inside an ODE right-hand side)."""
    s = (t - onset) / duration
    if s < 0.0 or s > 1.0:
        return 0.0
    if shape == "half-sine":
        return peak_force * math.sin(math.pi * s)
    if shape == "haversine":
        return 0.5 * peak_force * (1.0 - math.cos(2.0 * math.pi * s))
    return peak_force * min(s / peak_fraction, (1.0 - s) / (1.0 - peak_fraction))


def _phase(t, onset, duration):
    """Normalized time ``s = (t - onset) / duration`` and the mask ``0 <= s <= 1``."""
    s = (np.asarray(t, dtype=float) - onset) / duration
    return s, (s >= 0.0) & (s <= 1.0)


#: The parameters every pulse shape takes (one text for their docstrings, :func:`_pulse_shape`).
_PULSE_PARAMETERS = """
    Parameters
    ----------
    t : float or array_like
        Time [s].
    onset : float
        Pulse start [s].
    duration : float
        Pulse length [s], > 0.
    peak_force : float
        Peak force [N], > 0{peak}.{extra}

    Returns
    -------
    numpy.ndarray
        Force magnitude [N], same shape as ``t``: {returns}
    """


def _pulse_shape(summary, returns, *, peak="", extra=""):
    """Decorator: the pulse shape's docstring, its summary and return value around
    :data:`_PULSE_PARAMETERS`; ``peak`` completes the peak force's line, ``extra`` adds parameters."""
    def decorate(function):
        function.__doc__ = summary + "\n" + _PULSE_PARAMETERS.format(peak=peak, extra=extra, returns=returns)
        return function
    return decorate


_AT_MIDDLE = ", reached at ``onset + duration / 2``"


@_pulse_shape("Half-sine force pulse.",
              "``F_peak sin(pi (t - onset) / duration)`` on the pulse, 0 elsewhere.", peak=_AT_MIDDLE)
def half_sine(t, *, onset, duration, peak_force):
    _check_pulse_parameters(onset, duration, peak_force)
    return _half_sine(t, onset, duration, peak_force)


def _half_sine(t, onset, duration, peak_force):
    s, on = _phase(t, onset, duration)
    return np.where(on, peak_force * np.sin(np.pi * np.clip(s, 0.0, 1.0)), 0.0)


@_pulse_shape("Haversine (raised-cosine) force pulse, zero value and zero slope at both ends.",
              "``F_peak (1 - cos(2 pi s)) / 2`` with ``s = (t - onset) / duration`` on the pulse, 0 elsewhere.",
              peak=_AT_MIDDLE)
def haversine(t, *, onset, duration, peak_force):
    _check_pulse_parameters(onset, duration, peak_force)
    return _haversine(t, onset, duration, peak_force)


def _haversine(t, onset, duration, peak_force):
    s, on = _phase(t, onset, duration)
    return np.where(on, 0.5 * peak_force * (1.0 - np.cos(2.0 * np.pi * np.clip(s, 0.0, 1.0))), 0.0)


@_pulse_shape("Triangular force pulse.",
              "rising linearly from 0 at onset to ``peak_force`` at ``onset + peak_fraction * duration`` and "
              "falling linearly to 0 at the end.",
              extra="""
    peak_fraction : float, optional
        Time of the peak as a fraction of the duration [-], in (0, 1); default 0.5 (symmetric).""")
def triangle(t, *, onset, duration, peak_force, peak_fraction=0.5):
    _check_pulse_parameters(onset, duration, peak_force)
    if not (0.0 < peak_fraction < 1.0):
        raise ValueError(f"peak_fraction must be in (0, 1), got {peak_fraction!r}")
    return _triangle(t, onset, duration, peak_force, peak_fraction)


def _triangle(t, onset, duration, peak_force, peak_fraction):
    s, on = _phase(t, onset, duration)
    rising = s / peak_fraction
    falling = (1.0 - s) / (1.0 - peak_fraction)
    return np.where(on, peak_force * np.minimum(rising, falling), 0.0)


def tabulated(t, *, onset, times, forces):
    """Force pulse interpolated linearly from a table, zero outside the table's time span.

    Parameters
    ----------
    t : float or array_like
        Time [s].
    onset : float
        Time [s] at which table time 0 occurs (the table is shifted by ``onset``).
    times : array_like
        Table times [s], strictly increasing, finite.
    forces : array_like
        Table forces [N] (signed along the impact direction), finite.

    Returns
    -------
    numpy.ndarray
        Force [N], linear between knots on ``[onset + times[0], onset + times[-1]]``, 0 outside.
    """
    times = np.asarray(times, dtype=float)
    forces = np.asarray(forces, dtype=float)
    tt = np.asarray(t, dtype=float) - onset
    inside = (tt >= times[0]) & (tt <= times[-1])
    return np.where(inside, np.interp(tt, times, forces), 0.0)


def read_numeric_table(path, columns, what):
    """Read and validate a numeric CSV table whose first column is time [s].

    The file has ``len(columns)`` numeric columns; an optional first line of column names (a
    non-numeric first non-comment line) is skipped, as are empty lines and lines starting with ``#``.

    Parameters
    ----------
    path : str or pathlib.Path
        CSV file.
    columns : sequence of str
        Column descriptions with units, for messages (e.g. ``("time s", "force N")``).
    what : str
        What the table is, for messages (e.g. ``"force table"``).

    Returns
    -------
    numpy.ndarray (k, len(columns))
        The rows; the first column (time [s]) strictly increasing, k >= 2.

    Raises
    ------
    HeadneckError
        The file is missing or unreadable, a value is not a finite number, a row does not have
        ``len(columns)`` columns, time is not strictly increasing, or fewer than two rows are given;
        the message names the file and line.
    """
    path = Path(path)
    ncol = len(columns)
    spec = ", ".join(columns)
    text = read_text(path, what)
    rows = []
    header_allowed = True
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        first_line, header_allowed = header_allowed, False
        try:
            values = [float(cell) for cell in row]
        except ValueError:
            if first_line:
                continue  # header line
            raise HeadneckError(f"{path}, line {lineno}: {what} values must be numbers, got {row!r}") from None
        if len(values) != ncol:
            raise HeadneckError(f"{path}, line {lineno}: {what} rows need {ncol} columns ({spec}), "
                                f"got {len(values)}")
        if not all(math.isfinite(v) for v in values):
            raise HeadneckError(f"{path}, line {lineno}: {what} values must be finite, got {row!r}")
        rows.append((lineno, values))
    if len(rows) < 2:
        raise HeadneckError(f"{path}: {what} needs at least 2 rows ({spec}), got {len(rows)}")
    table = np.array([r[1] for r in rows])
    steps = np.diff(table[:, 0])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise HeadneckError(
            f"{path}, line {rows[k + 1][0]}: {what} time must be strictly increasing, "
            f"got {float(table[k + 1, 0])!r} s after {float(table[k, 0])!r} s"
        )
    return table


def read_force_table(path):
    """Times [s] (strictly increasing, spanning a positive duration) and forces [N] of a force-pulse table
    (CSV file, str or pathlib.Path: time [s], force [N]), read and checked by :func:`read_numeric_table`
    (whose :class:`HeadneckError` names the file and line of what is wrong)."""
    table = read_numeric_table(path, ("time s", "force N"), "force table")
    return table[:, 0].copy(), table[:, 1].copy()


# --------------------------------------------------------------------------------------------
# Pulse and Impact objects
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pulse:
    """A force-magnitude pulse F(t) [N].

    Parameters
    ----------
    shape : str
        One of :data:`PULSE_SHAPES`.
    onset : float
        Pulse start [s] (for ``table``: the time at which table time 0 occurs).
    duration : float
        Pulse length [s], > 0 (for ``table``: ignored on input, set from the table span).
    peak_force : float
        Peak force [N], > 0 (for ``table``: the table is rescaled so its largest absolute force
        equals ``peak_force``; ``None`` keeps the table as read).
    peak_fraction : float
        Triangle only: time of the peak as a fraction of the duration [-]; default 0.5.
    table_time, table_force : tuple of float
        Table only: knots [s] and forces [N] (see :meth:`from_table`).
    """

    shape: str
    onset: float = 0.0
    duration: float | None = None
    peak_force: float | None = None
    peak_fraction: float = 0.5
    table_time: tuple = field(default=(), repr=False)
    table_force: tuple = field(default=(), repr=False)

    def __post_init__(self):
        if self.shape not in PULSE_SHAPES:
            raise ValueError(f"shape must be one of {PULSE_SHAPES}, got {self.shape!r}")
        if not math.isfinite(self.onset):
            raise ValueError(f"onset must be finite, got {self.onset!r}")
        if self.shape == "table":
            times = np.asarray(self.table_time, dtype=float)
            forces = np.asarray(self.table_force, dtype=float)
            if times.ndim != 1 or times.size < 2 or forces.shape != times.shape:
                raise ValueError("table_time and table_force must be 1-D of equal length >= 2")
            if not (np.all(np.isfinite(times)) and np.all(np.isfinite(forces))):
                raise ValueError("table_time and table_force must be finite")
            if np.any(np.diff(times) <= 0):
                raise ValueError("table_time must be strictly increasing")
            if self.peak_force is not None:
                if not (math.isfinite(self.peak_force) and self.peak_force > 0):
                    raise ValueError(f"peak_force must be > 0 N, got {self.peak_force!r}")
                largest = float(np.max(np.abs(forces)))
                if largest == 0.0:
                    raise ValueError("cannot rescale an all-zero force table to peak_force")
                forces = forces * (self.peak_force / largest)
            object.__setattr__(self, "table_time", tuple(float(v) for v in times))
            object.__setattr__(self, "table_force", tuple(float(v) for v in forces))
            object.__setattr__(self, "duration", float(times[-1] - times[0]))
            object.__setattr__(self, "_times", np.asarray(self.table_time))
            object.__setattr__(self, "_forces", np.asarray(self.table_force))
        else:
            if self.duration is None or self.peak_force is None:
                raise ValueError(f"shape {self.shape!r} needs duration [s] and peak_force [N]")
            _check_pulse_parameters(self.onset, self.duration, self.peak_force)
            if self.shape == "triangle" and not (0.0 < self.peak_fraction < 1.0):
                raise ValueError(f"peak_fraction must be in (0, 1), got {self.peak_fraction!r}")

    @classmethod
    def from_table(cls, path, *, onset=0.0, peak_force=None):
        """Pulse from a CSV force table (see :func:`read_force_table`).

        Parameters
        ----------
        path : str or pathlib.Path
            CSV file with time [s] and force [N] columns.
        onset : float
            Time [s] at which table time 0 occurs.
        peak_force : float or None
            If given, the table is rescaled so its largest absolute force is this value [N].
        """
        times, forces = read_force_table(path)
        return cls("table", onset=onset, peak_force=peak_force,
                   table_time=tuple(times), table_force=tuple(forces))

    def __call__(self, t):
        """Force magnitude [N] at time(s) ``t`` [s]; same shape as ``t`` (a float for a float)."""
        if self.shape == "table":
            return tabulated(t, onset=self.onset, times=self._times, forces=self._forces)
        if isinstance(t, (float, int)):
            return _scalar_pulse(self.shape, float(t), self.onset, self.duration,
                                 self.peak_force, self.peak_fraction)
        if self.shape == "half-sine":
            return _half_sine(t, self.onset, self.duration, self.peak_force)
        if self.shape == "haversine":
            return _haversine(t, self.onset, self.duration, self.peak_force)
        return _triangle(t, self.onset, self.duration, self.peak_force, self.peak_fraction)

    def scalar_function(self):
        """``F(t)`` [N] at a float ``t`` [s] as one plain function: what calling the pulse with a float gives (the same
        operations), without its per-call dispatch on the shape and the type of ``t`` (a right-hand side calls it at
        every evaluation)."""
        if self.shape == "table":
            return self.__call__
        shape, onset, duration, peak, fraction = (self.shape, self.onset, self.duration, self.peak_force,
                                                  self.peak_fraction)

        def force(t):
            return _scalar_pulse(shape, float(t), onset, duration, peak, fraction)

        return force

    @property
    def start(self):
        """Time [s] at which the pulse begins."""
        return self.onset + (self.table_time[0] if self.shape == "table" else 0.0)

    @property
    def end(self):
        """Time [s] at which the pulse ends."""
        return self.start + self.duration

    @property
    def breakpoints(self):
        """Times [s] where F(t) is not smooth, sorted: an integrator should not step across them.

        Onset and end for every shape; also the peak for ``triangle``; every knot for ``table``.
        """
        if self.shape == "table":
            return tuple(self.onset + t for t in self.table_time)
        if self.shape == "triangle":
            return (self.onset, self.onset + self.peak_fraction * self.duration, self.end)
        return (self.onset, self.end)

    @property
    def maximum(self):
        """Largest absolute force of the pulse [N]."""
        if self.shape == "table":
            return float(np.max(np.abs(self.table_force)))
        return float(self.peak_force)


def _unit_vector(name, value):
    v = np.asarray(value, dtype=float)
    if v.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got {value!r}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise ValueError(f"{name} must not be the zero vector, got {value!r}")
    return v / norm


@dataclass(frozen=True)
class Impact:
    """A force pulse applied at a point fixed in the skull along a direction fixed in ground.

    Parameters
    ----------
    pulse : Pulse
        Force magnitude F(t) [N].
    point : tuple of 3 float
        Application point in the skull frame [m] (origin at the C0-C1 joint centre).
    direction : tuple of 3 float
        Direction of the force in ground [-]; normalized to unit length on construction.
    location : str or None
        Name of the location preset the point and direction came from (label only).
    """

    pulse: Pulse
    point: tuple
    direction: tuple
    location: str | None = None

    def __post_init__(self):
        p = np.asarray(self.point, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"point must be 3 finite numbers [m], got {self.point!r}")
        d = _unit_vector("direction", self.direction)
        object.__setattr__(self, "point", tuple(float(x) for x in p))
        object.__setattr__(self, "direction", tuple(float(x) for x in d))
        object.__setattr__(self, "_direction", d)

    def force(self, t):
        """Ground-frame force on the skull [N].

        Parameters
        ----------
        t : float or array_like of shape (n,)
            Time [s].

        Returns
        -------
        numpy.ndarray
            Shape (3,) for scalar ``t``, (n, 3) for a 1-D ``t`` [N].
        """
        magnitude = self.pulse(t)
        if isinstance(magnitude, float):
            return magnitude * self._direction
        return np.multiply.outer(magnitude, self._direction)

    @property
    def breakpoints(self):
        """Times [s] where the force is not smooth (see :attr:`Pulse.breakpoints`)."""
        return self.pulse.breakpoints

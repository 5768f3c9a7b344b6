"""Muscle-tendon strain (the paper's Eq. 8) and per-muscle summaries.

    ε(t) = (l_MT(t) − l_s) / l_s

with l_MT the muscle-tendon unit (MTU) length and l_s its slack (resting) length; the paper
reports ε in percent and reads > 10 % (some sources 15 %, Uchida & Delp 2021) as a high risk
of mechanical failure.

The functions know no model: which muscles a study reports and their names in a model are the
study's (the paper's six and their HYOID names: ``data/studies/paper_strain_muscles.csv``, read by
:mod:`headneck.studies.paper`). :func:`mtu_strain_summary` lists every requested muscle the model
lacks in ``missing`` instead of dropping it silently (and can be made to raise).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validation import as_time

__all__ = ["mtu_strain", "checked_slack_length", "MtuStrainSummary", "mtu_strain_summary", "paper_muscle_strain_summary"]



def mtu_strain(mtu_length, slack_length) -> np.ndarray:
    """Muscle-tendon strain, the paper's Eq. (8): (l_MT − l_s) / l_s.

    Parameters
    ----------
    mtu_length : array_like, shape (n_time, n_muscles) or (n_muscles,)
        MTU length l_MT [m].
    slack_length : array_like, shape (n_muscles,), or a scalar
        Slack (resting, force-free) length l_s [m], positive.

    Returns
    -------
    ndarray, shape of `mtu_length`
        Strain [-] (multiply by 100 for percent).
    """
    lmt = np.asarray(mtu_length, dtype=float)
    ls = checked_slack_length(slack_length, lmt.shape)
    strain = lmt - ls
    strain /= ls
    # the result's sum is finite when every length is (one reduction, no boolean temporary: the outputs
    # call this on every sample of every muscle); else the lengths themselves are checked
    if not np.isfinite(strain.sum()) and not np.all(np.isfinite(lmt)):
        raise ValueError("mtu_length must be finite (no NaN or inf)")
    return strain


def checked_slack_length(slack_length, shape):
    """The slack lengths l_s [m] of :func:`mtu_strain` as a float array, checked against MTU lengths of ``shape``:
    one per muscle (their last axis) or one scalar, finite and positive (ValueError otherwise)."""
    ls = np.asarray(slack_length, dtype=float)
    if ls.ndim > 1 or (ls.ndim == 1 and tuple(shape)[-1:] != ls.shape):  # one per muscle, or one scalar
        raise ValueError(f"slack_length must have one entry per muscle (last axis of mtu_length, "
                         f"shape {tuple(shape)}); got shape {ls.shape}")
    if not np.all(np.isfinite(ls)) or np.any(ls <= 0.0):
        raise ValueError(f"slack_length must be finite and positive [m]; got min {np.min(ls)!r}")
    return ls


@dataclass(frozen=True)
class MtuStrainSummary:
    """Per-muscle maximum strain over time.

    Attributes
    ----------
    max_strain : dict
        Muscle name -> max over time of ε [-], for requested muscles the model has.
    time_of_max : dict
        Muscle name -> time of that maximum [s] (index when no time axis was given).
    missing : tuple of str
        Requested muscles the model does not have (not reported, listed here).
    """

    max_strain: dict
    time_of_max: dict
    missing: tuple = field(default_factory=tuple)

    def report(self) -> str:
        """A human-readable table, naming missing muscles explicitly."""
        lines = [f"{name:30s} {100.0 * v:8.2f} %" for name, v in self.max_strain.items()]
        if self.missing:
            lines.append("not in the model (no strain reported): " + ", ".join(self.missing))
        return "\n".join(lines)


def mtu_strain_summary(strain, muscle_names, wanted=None, *, t=None, strict: bool = False) -> MtuStrainSummary:
    """Maximum over time of MTU strain for each requested muscle.

    Parameters
    ----------
    strain : array_like, shape (n_time, n_muscles)
        ε(t) [-] (see :func:`mtu_strain`).
    muscle_names : sequence of str, length n_muscles
        Column names of `strain`.
    wanted : sequence of str, optional
        Muscles to report, in order; default all.
    t : array_like, shape (n_time,), optional
        Sample times [s] for ``time_of_max``.
    strict : bool, optional
        Raise ValueError when a requested muscle is missing instead of listing it.

    Returns
    -------
    MtuStrainSummary
        ``max_strain`` [-], ``time_of_max`` [s], ``missing``.
    """
    eps = np.asarray(strain, dtype=float)
    names = [str(m) for m in muscle_names]
    if eps.ndim != 2:
        raise ValueError(f"strain must be a 2-D array (n_time, n_muscles); got shape {eps.shape}")
    if eps.shape[1] != len(names):
        raise ValueError(f"muscle_names must name every column of strain ({eps.shape[1]}); got {len(names)} names")
    if eps.shape[0] == 0:
        raise ValueError("strain must hold at least one time sample (empty record)")
    if not np.all(np.isfinite(eps)):
        raise ValueError("strain must be finite (no NaN or inf)")
    if len(set(names)) != len(names):
        raise ValueError("muscle_names must be unique")
    if t is not None:
        t = as_time(t, "t", min_samples=1)
        if t.size != eps.shape[0]:
            raise ValueError(f"t must have one sample per row of strain ({eps.shape[0]}); got {t.size} "
                             "(mismatched lengths)")
    wanted = names if wanted is None else [str(w) for w in wanted]
    index = {name: i for i, name in enumerate(names)}
    missing = tuple(w for w in wanted if w not in index)
    if strict and missing:
        raise ValueError(f"wanted muscles not in the model: {list(missing)}; the model has {len(names)} "
                         f"muscles, e.g. {names[:5]}")
    # one argmax over the columns (the first maximum of each, as a column's own argmax gives it)
    found = [w for w in wanted if w in index]
    cols = np.array([index[w] for w in found], dtype=np.intp)
    rows = np.argmax(eps[:, cols], axis=0) if cols.size else cols
    peaks = eps[rows, cols].tolist()
    when = (t[rows] if t is not None else rows.astype(float)).tolist()
    max_strain, time_of_max = dict(zip(found, peaks)), dict(zip(found, when))
    return MtuStrainSummary(max_strain, time_of_max, missing)


def paper_muscle_strain_summary(strain, muscle_names, mapping, *, t=None) -> MtuStrainSummary:
    """Strain summary for a study's named muscles, each reported under the model's names for it.

    Parameters
    ----------
    strain : array_like, shape (n_time, n_muscles)
        ε(t) [-].
    muscle_names : sequence of str
        Column names of `strain`.
    mapping : dict
        Study muscle -> tuple of model muscle names (empty where the model has none), e.g.
        :data:`headneck.studies.paper.HYOID_NAMES_FOR_PAPER_MUSCLES`. Study muscles with no
        counterpart and mapped names absent from `muscle_names` appear in ``missing``.
    t : array_like, optional
        Sample times [s].

    Returns
    -------
    MtuStrainSummary
        As :func:`mtu_strain_summary`.
    """
    wanted, unmapped = [], []
    for paper_name, model_names in mapping.items():
        if model_names:
            wanted.extend(model_names)
        else:
            unmapped.append(paper_name)
    s = mtu_strain_summary(strain, muscle_names, wanted, t=t)
    return MtuStrainSummary(s.max_strain, s.time_of_max, tuple(unmapped) + s.missing)

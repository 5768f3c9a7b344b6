"""The paper's study end to end: the 63 cases, the validation runs, Tables 1-3, the validation
table, figures in the manner of Figs. 4-11, time histories and a report of every claim.

:func:`run_study` runs ``data/studies/paper63.toml`` and ``data/studies/validation.toml`` with
:func:`headneck.studies.runner.run_sweep` (resuming finished cases) and :func:`write_study_outputs`
turns their summaries into

* ``tables/table1_locations``, ``table2_neck_strength``, ``table3_impact_types``,
  ``validation`` (``.csv`` and ``.md``): the paper's value, ours and the ratio ours/paper;
* ``figures/*.png``;
* ``REPORT.md``: each quantitative claim of the paper's abstract and discussion, ours beside it,
  and whether it holds.

Units. Tables 1-3 of the paper label the linear acceleration "g", but its numbers (194-237) are
what the common 1.2-1.5 kN force gives a 4.3 kg head in m/s², and every tabulated GAMBIT equals
sqrt((a/250)² + (α/25000)²) with those numbers entered as g (../shared/DESIGN.md). We compute in
true units and show BOTH readings: ours in m/s² beside the paper's number read as m/s², ours in g
beside it read as g, and GAMBIT both in true units and as the paper evidently computed it
(``GAMBIT_paper_reading``: our peak a in m/s² entered where g belongs).

Averages are plain means over the cases of each group, as the paper's tables are: Table 1 over
the 9 cases of a location (3 EM x 3 types), Table 2 over the 21 of a neck strength, Table 3 over
the 21 of an impact type. Failed cases are left out of the means and counted in ``n_cases``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path


from .. import __version__
from ..errors import HeadneckError
from .summary import _atomic_write_text, read_summary
from .design import load_design
from .runner import WorkerPool, _default_workers, run_sweeps
from .paper import (
    PAPER_DESIGN,
    QUICK_CASES,
    QUICK_OVERRIDES,
    TABLE_ROWS,
    VALIDATION_DESIGN,
    _TABLES,
    _fmt,
    _git_commit,
    _paper_rows,
    _same,
    group_means,
)
from ..paths import shown_path
from .report import _stored_commit, _stored_designs, _stored_sensitivity, preload_figures, write_study_outputs

__all__ = ['StudyResult', 'study_designs', 'run_study']


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------


@dataclass
class StudyResult:
    """The study's output directory, the two sweep reports and the files written."""

    out_dir: Path
    paper: object
    validation: object
    files: list
    wall_time_s: float
    #: wall time [s] of each phase of the run in this process: ``designs`` (reading them), ``cases``
    #: (running them and writing the summaries), ``outputs`` (tables, figures, REPORT.md)
    timings: dict = field(default_factory=dict)

    @property
    def success(self):
        return self.paper.success and self.validation.success


def study_designs(*, quick=False, design=None, validation_design=None):
    """The paper's design and the validation design (``quick``: 2 tiny cases of each).

    Parameters
    ----------
    quick : bool
        Two cases of each design, 20 ms simulated, 1 kHz output, rtol 1e-4 (a smoke run).
    design, validation_design : str or pathlib.Path, optional
        Other design files instead of ``data/studies/paper63.toml`` / ``validation.toml``.

    Returns
    -------
    (Design, Design)
    """
    overrides = QUICK_OVERRIDES if quick else None
    paper = load_design(design or PAPER_DESIGN, overrides=overrides)
    validation = load_design(validation_design or VALIDATION_DESIGN, overrides=overrides)
    if quick:
        paper = paper.subset([c for c in QUICK_CASES["paper63"] if c in {x.case_id for x in paper.cases}]
                             or [paper.cases[0].case_id, paper.cases[-1].case_id])
        validation = validation.subset(
            [c for c in QUICK_CASES["validation"] if c in {x.case_id for x in validation.cases}]
            or [validation.cases[0].case_id])
    return paper, validation


def run_study(out_dir="results/study", *, workers=None, dask=None, quick=False, design=None,
              validation_design=None, resume=True, progress=True, summarize_only=False, keep=None,
              sensitivity=None):
    """Run the 63 cases and the validation design, then write tables, figures and REPORT.md.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output directory: ``paper63/`` and ``validation/`` (sweeps), ``tables/``, ``figures/``,
        ``REPORT.md``, ``study.json``.
    workers, dask, resume, progress, summarize_only, keep
        As :func:`headneck.studies.runner.run_sweep` (``summarize_only``: run nothing, tabulate the files present;
        ``keep``: what each case file keeps, default each design's own; the time-history figure
        shows only cases whose trajectories were kept).
    quick, design, validation_design
        As :func:`study_designs`.
    sensitivity : str or pathlib.Path, optional
        As :func:`write_study_outputs` (recorded in ``study.json``).

    Returns
    -------
    StudyResult
    """
    start = time.perf_counter()
    timings = {}
    paper, validation = study_designs(quick=quick, design=design, validation_design=validation_design)
    out_dir = Path(out_dir)
    sensitivity = sensitivity if sensitivity is not None else _stored_sensitivity(out_dir)
    if sensitivity is not None and not (Path(sensitivity) / "design.toml").is_file():
        raise HeadneckError(f"{sensitivity}: not a sensitivity run (no design.toml); run headneck sensitivity first")
    # one pool for both designs' cases (costliest first) and then the figures; matplotlib imported here
    # while the cases run, and the figures drawn by fresh forks of this process (spawned workers: the same ones)
    n_cases = len(paper) + len(validation)
    n_workers = workers if workers is not None else _default_workers(n_cases)
    pool = WorkerPool(n_workers) if dask is None and n_workers > 0 else None
    timings["designs"] = time.perf_counter() - start
    try:
        rep_v, rep_p = run_sweeps([(validation, out_dir / "validation"), (paper, out_dir / "paper63")],
                                  workers=workers, dask=dask, resume=resume, progress=progress,
                                  summarize_only=summarize_only, keep=keep, pool=pool,
                                  meanwhile=lambda: preload_figures(pool))
        # summarize-only writes tables of cases run earlier: they keep the commit they were run at
        commit = (_stored_commit(out_dir) if summarize_only else None) or _git_commit()
        timings["cases"] = time.perf_counter() - start - timings["designs"]
        files = write_study_outputs(out_dir, quick=quick, git_commit=commit, design_source=shown_path(paper.source),
                                    validation_source=shown_path(validation.source), sensitivity=sensitivity,
                                    pool=pool)
    finally:
        if pool is not None:
            pool.close()
    wall = time.perf_counter() - start
    timings["outputs"] = wall - timings["designs"] - timings["cases"]
    computed = {"paper63": len(rep_p.computed), "validation": len(rep_v.computed)}
    meta = {
        "headneck_version": __version__,
        "git_commit": commit,
        "quick": quick,
        "designs": {"paper63": shown_path(paper.source), "validation": shown_path(validation.source)},
        "cases": {"paper63": len(paper), "validation": len(validation)},
        "computed": computed,
        "stopped": {**rep_p.stopped, **rep_v.stopped},
        "failed": {**rep_p.failed, **rep_v.failed},
        "wall_time_s_this_run": round(wall, 1),
        "cases_run": _cases_run(out_dir, commit, computed, round(wall, 1),
                                complete=computed == {"paper63": len(paper), "validation": len(validation)}),
        "sensitivity": str(sensitivity) if sensitivity is not None else None,
    }
    _atomic_write_text(out_dir / "study.json", json.dumps(meta, indent=1) + "\n")
    return StudyResult(out_dir, rep_p, rep_v, files + [out_dir / "study.json"], wall, timings)


def _cases_run(out_dir, commit, computed, wall, complete=False):
    """``study.json``'s ``cases_run``: the runs that computed the cases on file, oldest first, each
    ``{"git_commit", "computed": {design: count}, "wall_time_s"}``; the records found in ``out_dir/study.json``
    (none when it has none, None when it cannot say: see :func:`_stored_cases_run`) with this run's appended when
    it computed any case (a resumed run that found every case done, or ``--summarize-only``, adds none; after
    records that could not be read, an ``{"unknown": ...}`` entry stands for them); this run's alone when it
    computed every case of both designs (``complete``: the earlier runs' files were all replaced)."""
    if complete:
        return [{"git_commit": commit, "computed": computed, "wall_time_s": wall}]
    runs = _stored_cases_run(out_dir)
    if sum(computed.values()) == 0:
        return runs
    if runs is None:  # cases may be on file from runs nothing recorded
        runs = [{"unknown": "earlier runs whose record study.json did not keep"}]
    return runs + [{"git_commit": commit, "computed": computed, "wall_time_s": wall}]


def _stored_cases_run(out_dir):
    """The ``cases_run`` records of ``out_dir/study.json`` (a list); in a file written before that key, its own
    commit, counts and wall time as the one record when it computed any case; [] when there is no file yet; None
    when the file cannot say (unreadable, or an older file of a run that computed nothing)."""
    path = Path(out_dir) / "study.json"
    if not path.is_file():
        return []
    try:
        meta = json.loads(path.read_text())
        if "cases_run" in meta:
            runs = meta["cases_run"]
            return list(runs) if isinstance(runs, list) else None
        if sum(meta["computed"].values()) == 0:
            return None
        return [{"git_commit": meta["git_commit"], "computed": meta["computed"],
                 "wall_time_s": meta["wall_time_s_this_run"]}]
    except (OSError, ValueError, AttributeError, KeyError, TypeError):
        return None


# --------------------------------------------------------------------------------------------
# Coupled vs free mode, side by side
# --------------------------------------------------------------------------------------------


def compare_modes(coupled_dir, free_dir, out_path=None):
    """Tables 1-3 of two studies side by side: the paper, the coupled model and the free spine.

    Parameters
    ----------
    coupled_dir, free_dir : str or pathlib.Path
        Study directories (each with ``paper63/summary.csv``) run on the same design in
        ``coupling = "coupled"`` and ``"free"`` mode.
    out_path : str or pathlib.Path, optional
        Markdown file to write (default ``free_dir/COMPARISON.md``).

    Returns
    -------
    pathlib.Path
    """
    coupled_dir, free_dir = Path(coupled_dir), Path(free_dir)
    out_path = Path(out_path) if out_path is not None else free_dir / "COMPARISON.md"
    runs = {}
    for label, d in (("coupled", coupled_dir), ("free", free_dir)):
        rows = read_summary(d / "paper63")
        if not rows:
            raise HeadneckError(f"{d / 'paper63'}: no summary.csv (run `headneck study` there first)")
        runs[label] = (_paper_rows(rows), sum(r.get("status") != "success" for r in rows), len(rows))
        if label == "coupled":
            locked = [r["case_id"] for r in rows
                      if r.get("status") in ("stopped", "failed") and "gimbal lock" in r.get("message", "")]
    designs = {label: _stored_designs(d).get("paper63", str(d / "paper63" / "design.toml"))
               for label, d in (("coupled", coupled_dir), ("free", free_dir))}
    lines = ["# The 63 cases in coupled mode and in free mode, side by side", "",
             f"Coupled: `{coupled_dir}` (the OpenSim model: 6 coupled coordinates, 8 bushings). Free: "
             f"`{free_dir}` (24 independent level rotations, intervertebral discs and the cervical "
             "ligaments of `data/ligaments/` instead of the bushings). Designs: "
             f"`{designs['coupled']}` and `{designs['free']}`.", ""]
    for label, (_, n_failed, n) in runs.items():
        lines.append(f"* {label}: {n - n_failed} of {n} cases succeeded")
    lines += ["", "Each cell: paper / coupled / free (averages over the succeeded cases of each group; the "
              "paper's 'a' is labelled g but holds m/s^2, see REPORT.md).", "",
              "Read both modes against the last rows of each table: the largest level angle over its "
              "physiological range limit (mean over the group's cases) and how many cases carried a level past "
              "its range (the trajectories' `/levels/beyond_range`). Past its range a level is outside what "
              "its passive law was fitted to: in free mode the disc's exponential end range (fitted to a total "
              "passive moment of disc and ligaments at each level's limit, column total_moment_at_limit_Nm of "
              "`data/ligaments/discs.csv`, see its README) keeps growing there, so the neck moments of such cases "
              "(the 1210 N LVI pushes in particular, into the thousands of N m) say that the push exceeds what "
              "the passive model, or a neck, can take; in coupled mode the weak bushings let the neck turn far "
              "past its range"
              + (f" ({len(locked)} case(s) stop at bushing gimbal lock: {', '.join(locked)})." if locked else ".")
              , ""]
    for key, title, by, groups, paper, names in _TABLES:
        means = {label: group_means(cases, by, groups, [r[0] for r in TABLE_ROWS])
                 for label, (cases, _, _) in runs.items()}
        lines += [f"## {title}", "", "| quantity | " + " | ".join(names[g] for g in groups) + " |",
                  "|---|" + "---|" * len(groups)]
        for qn, pkey, label, unit in TABLE_ROWS:
            cells = [f"{_fmt(paper[pkey][g] if pkey else None)} / {_fmt(means['coupled'][g][qn])} / "
                     f"{_fmt(means['free'][g][qn])}"
                     for g in groups]
            lines.append(f"| {label} [{unit}] | " + " | ".join(cells) + " |")
        lr = {label: group_means(cases, by, groups, ["level_range_ratio"]) for label, (cases, _, _) in runs.items()}
        lines.append("| largest level angle / range limit [1] | " + " | ".join(
            f"- / {_fmt(lr['coupled'][g]['level_range_ratio'])} / {_fmt(lr['free'][g]['level_range_ratio'])}"
            for g in groups) + " |")
        past = {label: {g: sum(1 for c in cases if _same(c[by], g) and c["level_range_ratio"] > 1.0) for g in groups}
                for label, (cases, _, _) in runs.items()}
        lines.append("| cases with a level past its range (coupled / free) | "
                     + " | ".join(f"{past['coupled'][g]} / {past['free'][g]}" for g in groups) + " |")
        lines.append("| cases averaged (coupled / free) | "
                     + " | ".join(f"{means['coupled'][g]['n']} / {means['free'][g]['n']}" for g in groups) + " |")
        lines.append("")
    _atomic_write_text(out_path, "\n".join(lines) + "\n")
    return out_path

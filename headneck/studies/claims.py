"""The paper's claims checked against a study's tables (held, not held, with numbers), and their
accounting from a sensitivity run; see :mod:`headneck.studies.report`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..constants import from_g
from ..errors import HeadneckError
from .summary import read_summary
from .paper import LOCATIONS, PAPER_HIC_LABEL, PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3, PAPER_VALIDATION, STRENGTHS, TYPES, _fmt, case_quantities, group_means


# --------------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------------


def _claims(t1, t2, t3, cases, vcases, statistics=None):
    """(claim, paper's number, ours, holds, note) for every quantitative claim.

    ``statistics``, a list, receives one ``(label, value)`` per claim: the claim's number (its
    ratio, spread or margin), which :func:`claim_accounting` ranks the inputs by.
    """
    P1, P2, P3 = PAPER_TABLE1, PAPER_TABLE2, PAPER_TABLE3
    out = []

    def m1(q, g):
        return t1[g][q]

    def add(claim, paper_value, ours, holds, note="", stat=("", math.nan)):
        if "—" in ours or "nan" in ours:
            holds, note = "n/a", "cases missing (quick run or failures)"
        out.append((claim, paper_value, ours, holds, note))
        if statistics is not None:
            statistics.append((stat[0], float(stat[1])))

    def ratio_claim(claim, paper_stated, paper_table, ours, label):
        ok = math.isfinite(ours) and ours > 1 and abs(ours / paper_stated - 1) <= 0.25
        add(claim, f"{paper_stated:g} (its Table 1 gives {paper_table:.3g})", _fmt(ours),
            _holds(math.isfinite(ours) and ours > 1, ok),
            "", (label, ours))

    alpha = {g: m1("alpha", g) for g in LOCATIONS}
    best = max((g for g in LOCATIONS if math.isfinite(alpha[g])), key=lambda g: alpha[g], default=None)
    add("ALE has the highest average rotational acceleration of the 7 locations",
        f"ALE ({P1['alpha']['ALE']} rad/s^2)", f"{best} ({_fmt(alpha.get(best, math.nan))} rad/s^2)",
        "yes" if best == "ALE" else "no", "",
        ("alpha ALE / largest other", alpha["ALE"] / max(v for g, v in alpha.items() if g != "ALE")))
    ratio_claim("alpha: ALE / AC = 4.75 (4176 / 879)", 4.75, P1["alpha"]["ALE"] / P1["alpha"]["AC"],
                alpha["ALE"] / alpha["AC"], "alpha ALE / AC")
    ratio_claim("alpha: eccentric / central, anterior (AE / AC) = 1.51", 1.51, P1["alpha"]["AE"] / P1["alpha"]["AC"],
                alpha["AE"] / alpha["AC"], "alpha AE / AC")
    ratio_claim("alpha: eccentric / central, posterior (PE / PC) = 2.61", 2.61,
                P1["alpha"]["PE"] / P1["alpha"]["PC"], alpha["PE"] / alpha["PC"], "alpha PE / PC")
    lat = lambda t, q: (t["PLE"][q] + t["ALE"][q]) / 2  # noqa: E731
    ratio_claim("alpha: eccentric / central, lateral (mean(PLE, ALE) / LC) = 4.11", 4.11,
                (P1["alpha"]["PLE"] + P1["alpha"]["ALE"]) / 2 / P1["alpha"]["LC"], lat(t1, "alpha") / alpha["LC"],
                "alpha mean(PLE, ALE) / LC")
    ant = lambda t, q: (t["AC"][q] + t["AE"][q]) / 2  # noqa: E731
    post = lambda t, q: (t["PC"][q] + t["PE"][q]) / 2  # noqa: E731
    lat3 = lambda t, q: (t["LC"][q] + t["PLE"][q] + t["ALE"][q]) / 3  # noqa: E731
    P1t = {g: {q: P1[q][g] for q in P1} for g in LOCATIONS}
    ratio_claim("alpha: posterior / anterior impacts = 1.58", 1.58, post(P1t, "alpha") / ant(P1t, "alpha"),
                post(t1, "alpha") / ant(t1, "alpha"), "alpha posterior / anterior")
    ratio_claim("alpha: lateral / anterior impacts = 2.51", 2.51, lat3(P1t, "alpha") / ant(P1t, "alpha"),
                lat3(t1, "alpha") / ant(t1, "alpha"), "alpha lateral / anterior")
    ratio_claim("alpha: PLE / AC = 3.7 (discussion)", 3.7, P1["alpha"]["PLE"] / P1["alpha"]["AC"],
                alpha["PLE"] / alpha["AC"], "alpha PLE / AC")
    add("alpha: ALE > PLE (anterolateral more than posterolateral; COM at 0.52 : 0.48 of the head length)",
        f"{P1['alpha']['ALE']} > {P1['alpha']['PLE']}", f"{_fmt(alpha['ALE'])} vs {_fmt(alpha['PLE'])}",
        "yes" if alpha["ALE"] > alpha["PLE"] else "no", "", ("alpha ALE / PLE", alpha["ALE"] / alpha["PLE"]))

    a = {g: m1("a_m_s2", g) for g in LOCATIONS}
    ag = {g: m1("a_g", g) for g in LOCATIONS}
    lo, hi = min(a.values()), max(a.values())
    add("linear acceleration does not vary much with location: 194-218 'g' (max/min 1.12)",
        "194-218 (printed 'g'; = 194-218 m/s^2 or 1902-2138 m/s^2)",
        f"{_fmt(lo)}-{_fmt(hi)} m/s^2 = {_fmt(min(ag.values()))}-{_fmt(max(ag.values()))} g (max/min {_fmt(hi / lo)})",
        _holds(hi / lo <= 1.25, hi / lo <= 1.124 * 1.1),
        "numbers match the paper's only read as m/s^2" if 0.5 < np.mean(list(a.values())) / 204 < 2 else
        "ours is far from both readings of the paper's number", ("a max / min over locations", hi / lo))
    ecc = [a["AE"] / a["AC"], a["PE"] / a["PC"], (a["PLE"] + a["ALE"]) / 2 / a["LC"]]
    add("eccentric impacts give more linear acceleration than central, by < 10%",
        "AE/AC 1.05, PE/PC 1.00, lateral 1.04 (Table 1)",
        ", ".join(_fmt(e) for e in ecc), "yes" if all(1.0 < e < 1.1 for e in ecc) else "no", "",
        ("a eccentric / central, largest of 3", max(ecc)))
    lat_ratio = lat3(t1, "a_m_s2") / ((ant(t1, "a_m_s2") + post(t1, "a_m_s2")) / 2)
    plat = lat3(P1t, "a") / ((ant(P1t, "a") + post(P1t, "a")) / 2)
    add("lateral impacts give about 10% more linear acceleration than anterior and posterior",
        f"1.10 (its Table 1 gives {plat:.3f})", _fmt(lat_ratio), _holds(lat_ratio > 1, abs(lat_ratio - 1.10) <= 0.05),
        "", ("a lateral / (anterior, posterior)", lat_ratio))

    f = {g: m1("F_neck", g) for g in LOCATIONS}
    fr = max(f.values()) / min(f.values())
    add("neck force varies within 15% across locations (1290-1481 N); abstract: < 20% with location and strength",
        "1.15 (1291-1481 N)", f"{_fmt(min(f.values()))}-{_fmt(max(f.values()))} N (max/min {_fmt(fr)})",
        "yes" if fr <= 1.20 else "no", "", ("F_neck max / min over locations", fr))
    fs = [t2[em]["F_neck"] for em in STRENGTHS]
    add("neck force varies < 20% with neck strength", "1.07 (1336-1432 N)",
        f"{_fmt(min(fs))}-{_fmt(max(fs))} N (max/min {_fmt(max(fs) / min(fs))})",
        "yes" if max(fs) / min(fs) <= 1.20 else "no", "", ("F_neck max / min over EM", max(fs) / min(fs)))
    mom = {g: m1("M_neck", g) for g in LOCATIONS}
    mbest = max(mom, key=lambda g: mom[g])
    add("neck moment: ALE highest (9.43 N m), 5.85 x PC (1.61 N m)", "ALE; 5.86",
        f"{mbest}; ALE/PC = {_fmt(mom['ALE'] / mom['PC'])}",
        _holds(mbest == "ALE", mbest == "ALE" and abs(mom["ALE"] / mom["PC"] / 5.85 - 1) <= 0.25), "",
        ("M_neck ALE / PC", mom["ALE"] / mom["PC"]))
    mecc = [mom["AE"] / mom["AC"], mom["PE"] / mom["PC"], (mom["PLE"] + mom["ALE"]) / 2 / mom["LC"]]
    add("eccentric impacts give 10-157% more neck moment than central", "1.45, 2.58, 1.16 (Table 1)",
        ", ".join(_fmt(e) for e in mecc), _holds(all(e > 1 for e in mecc), all(1.1 <= e <= 2.57 * 1.1 for e in mecc)),
        "", ("M_neck eccentric / central, smallest of 3", min(mecc)))
    nic = {g: m1("NIC", g) for g in LOCATIONS}
    add("NIC: lateral impacts higher than anterior and posterior", "17.2-24.2 vs 14.9-15.8 m^2/s^2",
        f"lateral {_fmt(min(nic[g] for g in ('LC', 'PLE', 'ALE')))}-{_fmt(max(nic[g] for g in ('LC', 'PLE', 'ALE')))}"
        f" vs {_fmt(min(nic[g] for g in ('AC', 'AE', 'PC', 'PE')))}-{_fmt(max(nic[g] for g in ('AC', 'AE', 'PC', 'PE')))}",
        "yes" if min(nic[g] for g in ("LC", "PLE", "ALE")) > max(nic[g] for g in ("AC", "AE", "PC", "PE")) else "no",
        "NIC (Bostrom 1996) uses the anterior-posterior (x) relative motion of head and T1 only, which a "
        "lateral push hardly drives",
        ("NIC smallest lateral / largest sagittal",
         min(nic[g] for g in ("LC", "PLE", "ALE")) / max(nic[g] for g in ("AC", "AE", "PC", "PE"))))
    gam = {g: m1("GAMBIT", g) for g in LOCATIONS}
    gamp = {g: m1("GAMBIT_paper_reading", g) for g in LOCATIONS}
    add("GAMBIT 0.79-0.83 for every location except one at 0.89 (text: PLE; Table 1: ALE)",
        "0.79-0.89", f"true units {_fmt(min(gam.values()))}-{_fmt(max(gam.values()))}; paper's reading "
                     f"{_fmt(min(gamp.values()))}-{_fmt(max(gamp.values()))}",
        "yes" if 0.7 <= min(gamp.values()) and max(gamp.values()) <= 1.0 else "no",
        "judged on the paper's reading; in true units GAMBIT is ~10x smaller",
        ("GAMBIT (paper's reading) largest over locations", max(gamp.values())))

    spread = {}
    for qn in ("a_m_s2", "alpha", "GAMBIT", "F_neck", "M_neck", "NIC"):
        vals = [t2[em][qn] for em in STRENGTHS]
        spread[qn] = max(vals) / min(vals) - 1
    pspread = {q: max(P2[q].values()) / min(P2[q].values()) - 1 for q in P2}
    add("neck strength changes every average by < 10%",
        "< 10% (its Table 2: " + ", ".join(f"{q} {100 * v:.0f}%" for q, v in pspread.items()) + ")",
        ", ".join(f"{q} {100 * v:.0f}%" for q, v in spread.items()),
        "yes" if all(v < 0.10 for v in spread.values()) else "no",
        "the paper's own M_neck spread is 22%", ("largest spread over EM", max(spread.values())))

    for qn, pkey, label, stated in (("GAMBIT", "GAMBIT", "GAMBIT", (1.44, 1.54)), ("NIC", "NIC", "NIC", (1.24, 1.68)),
                                    ("a_m_s2", "a", "linear acceleration", (1.45, 1.54)),
                                    ("alpha", "alpha", "rotational acceleration", (1.18, 1.35))):
        ours = (t3["IVI"][qn] / t3["LVI"][qn], t3["HVI"][qn] / t3["LVI"][qn])
        ptab = (P3[pkey]["IVI"] / P3[pkey]["LVI"], P3[pkey]["HVI"] / P3[pkey]["LVI"])
        add(f"{label}: IVI / LVI = {stated[0]}, HVI / LVI = {stated[1]}",
            f"{stated[0]}, {stated[1]} (Table 3: {ptab[0]:.3g}, {ptab[1]:.3g})", f"{_fmt(ours[0])}, {_fmt(ours[1])}",
            _holds(all(o > 1 for o in ours), all(abs(o / s - 1) <= 0.25 for o, s in zip(ours, stated))),
            "", (f"{qn} min(IVI, HVI) / LVI", min(ours)))
    if cases:
        for qn, label, pv in (("a_m_s2", "linear acceleration [m/s^2] (paper: 251 'g')", 251),
                              ("alpha", "rotational acceleration [rad/s^2]", 4859),
                              ("GAMBIT_paper_reading", "GAMBIT, paper's reading", 1.02),
                              ("NIC", "NIC [m^2/s^2]", 30.28)):
            best_case = max(cases, key=lambda c: c[qn] if math.isfinite(c[qn]) else -1)
            top = {t: max((c[qn] for c in cases if c["impact_type"] == t and math.isfinite(c[qn])), default=math.nan)
                   for t in TYPES}
            add(f"the maximum {label} over the 63 cases is an HVI case", f"HVI, {pv}",
                f"{best_case['impact_type']} ({best_case['case_id']}), {_fmt(best_case[qn])}",
                "yes" if best_case["impact_type"] == "HVI" else "no", "",
                (f"{qn}: largest HVI / largest LVI, IVI", top["HVI"] / max(top["LVI"], top["IVI"])))
    for typ in ("LVI", "HVI"):
        pv = PAPER_VALIDATION[typ]
        mine = {float(c["eccentric_multiplier"]): c for c in vcases if c["impact_type"] == typ}
        for qn, pkey, label in (("HIC15", "HIC", "HIC15"), ("HIC36", "HIC", "HIC36"), ("a_g", "a", "a [g]")):
            ours = [mine[em][qn] if em in mine else math.nan for em in STRENGTHS]
            exp = pv["experiment"][pkey]
            within = [abs(o / exp - 1) <= 0.25 for o in ours if math.isfinite(o)]
            add(f"validation {typ}: our {label} at EM 1.2 / 1.4 / 1.8 matches the experiment "
                f"({PAPER_HIC_LABEL[typ] if pkey == 'HIC' else 'max resultant a (g)'} = {exp})",
                f"{exp} (paper's sims: {pv[1.2][pkey]}, {pv[1.4][pkey]}, {pv[1.8][pkey]})",
                " / ".join(_fmt(o) for o in ours),
                "yes" if within and all(within) else "no",
                "" if pkey == "HIC" else f"= {' / '.join(_fmt(from_g(o)) for o in ours)} m/s^2",
                (f"{typ} {label} mean / experiment", float(np.mean(ours)) / exp))
    return out


#: the cached accountings kept (one per key: code, paper data and run content; the newest kept)
_CACHE_KEEP = 8


def _accounting_key(sdir):
    """The claim accounting's cache key for the run ``sdir``: a SHA-256 of everything its result depends
    on, the run's ``design.toml`` and ``summary.csv``, the paper's numbers (``data/studies/paper_*.csv``),
    the source of every headneck module and the numpy and SALib versions; None when the run's files cannot
    be read (then nothing is cached)."""
    import hashlib
    from importlib import metadata

    from .paper import STUDIES_DIR

    package = Path(__file__).resolve().parents[1]
    files = [(p.name, p) for p in (sdir / "design.toml", sdir / "summary.csv", *sorted(STUDIES_DIR.glob("paper_*.csv")))]
    files += [(p.relative_to(package).as_posix(), p) for p in sorted(package.rglob("*.py"))]
    h = hashlib.sha256()
    try:
        for label, path in files:
            h.update(label.encode() + b"\0" + path.read_bytes() + b"\0")
    except OSError:
        return None
    for dist in ("numpy", "SALib"):
        try:
            h.update(f"{dist} {metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{dist} -".encode())
    return h.hexdigest()[:32]


#: the environment variable naming the claim accounting's cache directory
CACHE_ENV = "HEADNECK_CACHE_DIR"


def cache_dir():
    """The user cache directory of the claim accounting (a :class:`pathlib.Path`, not created here):
    ``$HEADNECK_CACHE_DIR``, else ``$XDG_CACHE_HOME/headneck`` (XDG Base Directory Specification 0.8:
    a relative ``XDG_CACHE_HOME`` is ignored), else ``~/.cache/headneck``; None when there is no home
    directory either (``HOME`` unset and no passwd entry: then nothing is cached). Never the run's own
    directory, which is only an input (e.g. the committed ``results/sensitivity/claims``)."""
    import os

    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        return Path(xdg) / "headneck"
    try:
        return Path.home() / ".cache" / "headneck"
    except (RuntimeError, KeyError, OSError):  # "Could not determine home directory."
        return None


def _cache_file(sdir):
    """The cache file of the claim accounting of the run ``sdir`` in :func:`cache_dir` (None: the run's
    files cannot be read, or there is no cache directory). Its name is the content key only: copies of a run
    share it."""
    where = cache_dir()
    key = None if where is None else _accounting_key(sdir)
    return None if key is None else where / f"claim_accounting-{key}.json"


def _read_cache(cache, sdir):
    """The stored accounting of ``cache`` with the run's directory set to ``sdir`` (not stored: the key covers
    the run's content, not where it is), or None."""
    import json

    if cache is None:
        return None
    try:
        stored = json.loads(cache.read_text(encoding="utf-8"))
        stored["run"] = {"dir": str(sdir), **stored["run"]}
    except (OSError, ValueError, TypeError, KeyError):
        return None
    return stored


def cached_claim_accounting(sensitivity_dir):
    """The claim accounting of a sensitivity run as :func:`claim_accounting` stored it for the same run
    content, paper data and code, or None (not computed yet, or it cannot be read)."""
    sdir = Path(sensitivity_dir)
    return _read_cache(_cache_file(sdir), sdir)


def claim_accounting(sensitivity_dir):
    """Every claim at every point of a sensitivity run over the study's groups, and what moves it
    (:func:`_claim_accounting`), kept in the user cache directory.

    The result depends only on the finished run, the paper's numbers and the code, none of which a study
    changes, so it is computed once and stored as ``claim_accounting-<key>.json`` in :func:`cache_dir` (the
    key: :func:`_accounting_key`, the run's content, not its path; the run's directory is not stored but set
    on reading; the newest few files are kept); a study, or the next call, then reads it
    (:func:`cached_claim_accounting`) instead of computing it again (~0.5 s of CPU, most of it SALib's
    import for the run's sample). Nothing is written into the run's directory; when the cache directory
    cannot be written the accounting is computed each time. The result is the same either way: it goes
    through JSON both times (tuples become lists).
    Parameters and returns as :func:`_claim_accounting`.
    """
    import json

    from ..atomic import atomic_output

    sdir = Path(sensitivity_dir)
    cache = _cache_file(sdir)
    cached = _read_cache(cache, sdir)
    if cached is not None:
        return cached
    result = _claim_accounting(sdir)
    text = json.dumps({**result, "run": {k: v for k, v in result["run"].items() if k != "dir"}})
    if cache is not None:
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(cache) as tmp:
                Path(tmp).write_text(text, encoding="utf-8")
            for old in sorted(cache.parent.glob("claim_accounting-*.json"), key=lambda p: p.stat().st_mtime)[:-_CACHE_KEEP]:
                old.unlink(missing_ok=True)
        except OSError:  # a cache directory that cannot be written: computed again next time
            pass
    return json.loads(json.dumps(result))


def _claim_accounting(sensitivity_dir):
    """Every claim at every point of a sensitivity run over the study's groups, and what moves it.

    The run (:mod:`headneck.studies.sensitivity`, e.g. ``data/studies/sensitivity_claims.toml``) must have
    groups with ``role = "paper63"`` (one per location and impact type) and may have groups with
    ``role = "validation"`` (one per impact type). Point ``i`` of its sample is one small study: the
    groups' cases at that point are tabulated as :func:`write_study_outputs` does (one neck
    strength, the point's EM, so the claims about the three neck strengths cannot be judged at a
    point) and :func:`_claims` judges every claim on it. The claim's statistic (its ratio, spread or
    margin) over the points gives the Morris indices of the inputs on the claim itself.

    Parameters
    ----------
    sensitivity_dir : str or pathlib.Path
        A finished ``headneck sensitivity`` run (``design.toml``, ``summary.csv``).

    Returns
    -------
    dict
        ``run`` (name, method, points, inputs, coupling, vertebral inertia variant, source) and ``claims``: per claim, in
        :func:`_claims` order, ``claim``, ``statistic`` (label), ``n_points``, ``n_yes``,
        ``n_direction`` ("direction only"), ``n_judged`` (points where the claim could be judged),
        ``top`` (list of ``(input, mu_star, mu_star_conf)``, largest first; Sobol': ``ST``) and
        ``example`` (the input values of a point where the claim holds, else where it holds in
        direction, else None).
    """
    from ..io.case import parse_case
    from .sensitivity import analyze_sample, parse_sensitivity_design

    sdir = Path(sensitivity_dir)
    source = sdir / "design.toml"
    try:
        text = source.read_text(encoding="utf-8")
    except OSError as exc:
        raise HeadneckError(f"{sdir}: not a sensitivity run ({exc.strerror or exc})") from None
    design = parse_sensitivity_design(text, source=str(source), cases_at=(0,))  # point 0: each group's place
    roles = {g: spec["role"] for g, spec in design.groups.items()}
    if "paper63" not in roles.values():
        raise HeadneckError(f"{source}: no [groups.<name>] with role = \"paper63\" (one per location and type)")
    where = {}
    for c in design.sweep.cases:
        g = c.factor_values["group"]
        if g not in where:
            case = parse_case(c.case_text)
            where[g] = (case.impact.location, case.impact.impact_type, case.model.coupling,
                        case.model.vertebra_inertia)
    rows = {r["case_id"]: r for r in read_summary(sdir)}
    quantities = list(case_quantities(next(iter(rows.values()))).keys()) if rows else []
    judged, stats = [], []
    for i in range(design.n_points):
        cases, vcases = [], []
        for g, role in roles.items():
            row = rows.get(design.case_id(g, i))
            if row is None or row.get("status") != "success" or role not in ("paper63", "validation"):
                continue
            q = case_quantities(row)
            loc, typ = where[g][:2]
            q.update(location=loc, impact_type=typ, case_id=design.case_id(g, i))
            if role == "paper63":
                cases.append({**q, "eccentric_multiplier": math.nan})  # one EM per point: no Table 2
            else:
                vcases += [{**q, "eccentric_multiplier": em} for em in STRENGTHS]
        st = []
        with np.errstate(divide="ignore", invalid="ignore"):
            claims = _claims(group_means(cases, "location", LOCATIONS, quantities),
                             group_means(cases, "eccentric_multiplier", STRENGTHS, quantities),
                             group_means(cases, "impact_type", TYPES, quantities), cases, vcases, statistics=st)
        judged.append([c[3] for c in claims])
        stats.append(st)
    names = [c[0] for c in claims]
    key = "mu_star" if design.method == "morris" else "ST"
    out = []
    for j, name in enumerate(names):
        y = np.array([stats[i][j][1] for i in range(design.n_points)], float)
        y[~np.isfinite(y)] = math.nan
        res = analyze_sample(design.inputs, design.settings, design.unit, y)
        conf = res[f"{key}_conf" if key == "ST" else "mu_star_conf"]
        order = [k for k in np.argsort(-np.nan_to_num(res[key], nan=-np.inf)) if math.isfinite(res[key][k])]
        holds = [judged[i][j] for i in range(design.n_points)]
        best = next((i for i, h in enumerate(holds) if h == "yes"),
                    next((i for i, h in enumerate(holds) if h == "direction only"), None))
        out.append({"claim": name, "statistic": stats[0][j][0], "n_points": design.n_points,
                    "n_yes": holds.count("yes"), "n_direction": holds.count("direction only"),
                    "n_judged": sum(h != "n/a" for h in holds),
                    "top": [(design.inputs[k], float(res[key][k]), float(conf[k])) for k in order[:3]],
                    "example": None if best is None else _point_values(design, best)})
    return {"run": {"dir": str(sdir), "name": design.name, "method": design.method, "points": design.n_points,
                    "inputs": list(design.inputs), "coupling": sorted({w[2] for w in where.values()}),
                    "inertia": sorted({w[3] for w in where.values()}), "groups": len(design.groups)},
            "claims": out}


def _point_values(design, i):
    """Input -> value (text) at point ``i``: the value where every group has the same range, else the
    unit coordinate ("0.67 of its group's range")."""
    out = {}
    for j, name in enumerate(design.inputs):
        specs = {spec["inputs"][name] for spec in design.groups.values()}
        u = float(design.unit[i, j])
        if len(specs) > 1:
            out[name] = f"{u:.2f} of its group's range"
            continue
        value = next(iter(specs)).value(u)
        out[name] = _fmt(value) if isinstance(value, float) else value
    return out


def _accounting_lines(claims, accounting, study_coupling, study_inertia="file"):
    run = accounting["run"]
    run_inertia = run.get("inertia", ["file"])
    other_model = []  # how the run's model differs from this study's
    if study_coupling not in run["coupling"]:
        other_model.append(f"{', '.join(run['coupling'])} mode, not this study's {study_coupling} mode")
    if study_inertia not in run_inertia:
        other_model.append(f"vertebral inertias {', '.join(map(repr, run_inertia))}, not this study's {study_inertia!r}")
    lines = ["", "## What moves each claim, and whether the documented ranges can make it hold", "",
             f"Reading: the tables and claims above use the study's inputs as documented in its design files "
             f"(nothing here is fitted or tuned). This section explains them with the sensitivity run "
             f"`{run['dir']}` (design `{run['name']}`: {run['method']} over {len(run['inputs'])} inputs "
             f"({', '.join(run['inputs'])}) within the ranges and reasons of its design file, "
             f"{run['points']} points, {run['groups']} groups: every location x impact type of the study and "
             f"the validation pulses, {', '.join(run['coupling'])} mode, vertebral inertias "
             f"{', '.join(map(repr, run_inertia))}). At each point the claim is judged as "
             "above on the groups' cases at that point (one neck strength per point, so the claims about the "
             "three neck strengths are not judged there); 'top inputs' are the Morris mu* of the claim's "
             "statistic (in its own unit, per full range of the input, with the 95% confidence half-width).",
             ""]
    if other_model:
        lines += [f"Note: the run's model has {'; '.join(other_model)}, so its rankings and points are that "
                  "model's, not this one's.", ""]
    lines += ["| claim | holds here | statistic | holds at points: yes / direction only / judged | top inputs (mu*) | "
              "a point where it holds (or in direction) |", "|---|---|---|---|---|---|"]
    by_name = {a["claim"]: a for a in accounting["claims"]}
    n_fail = n_some = n_dir = 0
    for claim, _paper, _ours, holds, _note in claims:
        a = by_name.get(claim)
        if a is None:
            lines.append(f"| {claim} | {holds} | (not in the run) | | | |")
            continue
        top = "; ".join(f"{n} {_fmt(v)} ± {_fmt(c)}" for n, v, c in a["top"]) or "n/a"
        ex = "none" if a["example"] is None else ", ".join(f"{k} {v}" for k, v in a["example"].items())
        lines.append(f"| {claim} | {holds} | {a['statistic']} | {a['n_yes']} / {a['n_direction']} / {a['n_judged']} "
                     f"| {top} | {ex} |")
        if holds != "yes":
            n_fail += 1
            n_some += a["n_yes"] > 0
            n_dir += a["n_yes"] == 0 and a["n_direction"] > 0
    where = "" if not other_model else " (the run's points, of its other model)"
    lines += ["", f"Of the {n_fail} claims that do not fully hold at the study's inputs, {n_some} hold at one or "
                  f"more points inside the documented ranges{where}, {n_dir} more hold there in direction only, and "
                  f"{n_fail - n_some - n_dir} hold at none of the {run['points']} points (or cannot be judged at one point)."]
    return lines


def _holds(direction, quantitative):
    if direction and quantitative:
        return "yes"
    if direction:
        return "direction only"
    return "no"

"""The study's output phase: the per-case bar figures (one collection of bars per panel) draw what one
``ax.bar`` call per impact type and neck strength drew, and the claim accounting is computed once per
sensitivity run, paper data and code (its cache), with the same result as computing it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from headneck.errors import HeadneckError
from headneck.studies import claims as claims_module
from headneck.studies.claims import cached_claim_accounting, claim_accounting
from headneck.studies.figures import _DPI, _figure, _grouped_bars
from headneck.studies.paper import LOCATIONS, STRENGTHS, TYPES, _same

REPO = Path(__file__).resolve().parents[1]
SENSITIVITY = REPO / "results" / "sensitivity" / "claims"


def _cases():
    """63 cases with distinct values, one missing (PE LVI EM 1.8), one NaN (AC HVI EM 1.2) and a later
    duplicate of LC IVI EM 1.4 (the first is drawn)."""
    rng = np.random.default_rng(3)
    out = [{"location": loc, "impact_type": typ, "eccentric_multiplier": em, "q": float(rng.uniform(1.0, 9.0))}
           for loc in LOCATIONS for typ in TYPES for em in STRENGTHS]
    out = [c for c in out if (c["location"], c["impact_type"], c["eccentric_multiplier"]) != ("PE", "LVI", 1.8)]
    next(c for c in out if (c["location"], c["impact_type"], c["eccentric_multiplier"]) == ("AC", "HVI", 1.2))["q"] = np.nan
    out.append({"location": "LC", "impact_type": "IVI", "eccentric_multiplier": 1.4 + 1e-12, "q": 50.0})
    return out


def _bars_one_artist_each(ax, cases, quantity, ylabel):
    """The bars as the figures drew them before (one Rectangle artist each, nine ``ax.bar`` calls)."""
    colours = {"LVI": "#4c72b0", "IVI": "#dd8452", "HVI": "#55a868"}
    shades = {1.2: 0.45, 1.4: 0.7, 1.8: 1.0}
    x = np.arange(len(LOCATIONS))
    k = 0
    for typ in TYPES:
        for em in STRENGTHS:
            vals = []
            for loc in LOCATIONS:
                m = [c[quantity] for c in cases if c["location"] == loc and c["impact_type"] == typ
                     and _same(c["eccentric_multiplier"], em)]
                vals.append(m[0] if m else np.nan)
            ax.bar(x + (k - 4) * 0.09, vals, 0.09, color=colours[typ], alpha=shades[em], label=f"{typ} EM {em}")
            k += 1
    ax.set_xticks(x, LOCATIONS)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def _pixels(draw):
    fig, ax = _figure(1, 1, (10, 3.6))
    handles = draw(ax)
    ax.legend(**({"handles": handles} if handles else {}), ncol=9, fontsize=6.5, loc="upper center",
              bbox_to_anchor=(0.5, 1.22))
    fig.tight_layout()
    fig.canvas.draw()
    assert fig.dpi == _DPI
    return np.asarray(fig.canvas.buffer_rgba()).copy(), ax


def test_the_bars_of_a_collection_draw_what_one_artist_a_bar_drew():
    cases = _cases()
    new, ax_new = _pixels(lambda ax: _grouped_bars(ax, cases, "q", "q [-]"))
    old, ax_old = _pixels(lambda ax: _bars_one_artist_each(ax, cases, "q", "q [-]"))
    assert ax_new.get_ylim() == ax_old.get_ylim() and ax_new.get_xlim() == ax_old.get_xlim()
    assert ax_new.get_ylim()[0] == 0.0  # the bars' bottoms stay the y axis's sticky edge
    assert len(ax_new.collections) == 1 and len(ax_new.collections[0].get_paths()) == 61  # 63 - missing - NaN
    assert np.array_equal(new, old)


def _run_copy(dest):
    """The committed sensitivity run's two files the accounting reads, copied to ``dest``."""
    if not (SENSITIVITY / "design.toml").is_file():
        pytest.skip("needs the committed results/sensitivity/claims")
    dest.mkdir()
    for name in ("design.toml", "summary.csv"):
        shutil.copy(SENSITIVITY / name, dest / name)
    return dest


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty claim-accounting cache directory of this test (``HEADNECK_CACHE_DIR``)."""
    path = tmp_path / "user_cache" / "headneck"
    monkeypatch.setenv(claims_module.CACHE_ENV, str(path))
    return path


def _files(root):
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


def test_the_claim_accounting_is_computed_once_per_run_and_code(tmp_path, monkeypatch, cache):
    run = _run_copy(tmp_path / "run")
    assert cached_claim_accounting(run) is None
    first = claim_accounting(run)
    assert len(list(cache.glob("claim_accounting-*.json"))) == 1
    computed = claims_module._claim_accounting
    assert cached_claim_accounting(run) == first == claim_accounting(run)  # read back, not computed

    def not_again(sdir):
        raise AssertionError("computed again")

    monkeypatch.setattr(claims_module, "_claim_accounting", not_again)
    assert claim_accounting(run) == first
    # another run (its summary changed) is another key: computed, not the first run's result
    with open(run / "summary.csv", "a", encoding="utf-8") as fh:
        fh.write("\n")
    assert cached_claim_accounting(run) is None
    with pytest.raises(AssertionError, match="computed again"):
        claim_accounting(run)
    monkeypatch.setattr(claims_module, "_claim_accounting", computed)
    assert claim_accounting(run) == first  # a blank line changes no number
    assert len(list(cache.glob("claim_accounting-*.json"))) == 2
    assert _files(run) == ["design.toml", "summary.csv"]  # nothing written into the run (an input)
    # and another code: the key covers every module's source
    monkeypatch.setattr(claims_module, "_accounting_key", lambda sdir: "0" * 32)
    assert cached_claim_accounting(run) is None


def test_a_copy_of_a_run_reads_the_cache_and_reports_its_own_directory(tmp_path, monkeypatch, cache):
    run = _run_copy(tmp_path / "run")
    first = claim_accounting(run)
    assert first["run"]["dir"] == str(run)
    copy = tmp_path / "elsewhere" / "copy"
    shutil.copytree(run, copy)

    def not_again(sdir):
        raise AssertionError("computed again")

    monkeypatch.setattr(claims_module, "_claim_accounting", not_again)
    for got in (claim_accounting(copy), cached_claim_accounting(copy)):  # the same content: read, not computed
        assert got["run"]["dir"] == str(copy)
        assert {**got, "run": {**got["run"], "dir": str(run)}} == first
    acc = claim_accounting(copy)
    lines = "\n".join(claims_module._accounting_lines([(c["claim"], "", "", "no", "") for c in acc["claims"]], acc,
                                                     "coupled"))  # the report's lines
    assert f"`{copy}`" in lines and str(run) not in lines
    monkeypatch.chdir(tmp_path)  # the same run spelled relative to the working directory
    assert claim_accounting("run")["run"]["dir"] == "run"
    assert not any("dir" in json.loads(p.read_text())["run"] for p in cache.glob("*.json"))  # no path stored


def test_an_accounting_cache_that_cannot_be_written_or_read_is_computed(tmp_path, monkeypatch, cache):
    run = _run_copy(tmp_path / "run")
    cache.parent.mkdir(parents=True)
    cache.write_text("a file where the cache directory goes")
    first = claim_accounting(run)  # nothing stored, no error
    assert cache.is_file() and cached_claim_accounting(run) is None
    computed = []
    monkeypatch.setattr(claims_module, "_claim_accounting",
                        lambda sdir, f=claims_module._claim_accounting: computed.append(sdir) or f(sdir))
    assert claim_accounting(run) == first and len(computed) == 1  # computed again, each time
    cache.unlink()
    claim_accounting(run)
    stored = next(cache.glob("claim_accounting-*.json"))
    stored.write_text("{not json")
    assert cached_claim_accounting(run) is None and claim_accounting(run) == first
    stored.write_text('{"claims": []}')  # valid JSON without the run
    assert cached_claim_accounting(run) is None and claim_accounting(run) == first
    assert _files(run) == ["design.toml", "summary.csv"]
    with pytest.raises(HeadneckError, match="not a sensitivity run"):
        claim_accounting(tmp_path / "nothing")


def test_the_cache_directory_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(claims_module.CACHE_ENV, str(tmp_path / "mine"))
    assert claims_module.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv(claims_module.CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert claims_module.cache_dir() == tmp_path / "xdg" / "headneck"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative")  # not absolute: ignored (XDG Base Directory Specification)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert claims_module.cache_dir() == tmp_path / "home" / ".cache" / "headneck"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert claims_module.cache_dir() == tmp_path / "home" / ".cache" / "headneck"


def test_without_a_home_directory_the_accounting_is_computed_and_not_cached(tmp_path, monkeypatch):
    """HOME unset and no passwd entry (a container under an arbitrary uid): Path.home() raises; no cache, no error."""
    run = _run_copy(tmp_path / "run")
    monkeypatch.delenv(claims_module.CACHE_ENV)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert claims_module.cache_dir() is None and cached_claim_accounting(run) is None
    first = claim_accounting(run)
    assert first["run"]["dir"] == str(run) and first["claims"] and claim_accounting(run) == first
    assert _files(run) == ["design.toml", "summary.csv"]


def _freeze_count_and_fail(fail):
    import gc

    count = gc.get_freeze_count()
    if fail:
        raise ValueError("the job failed")
    return count


def test_an_output_job_runs_with_the_objects_before_it_frozen_and_leaves_the_collector_as_it_was():
    import gc

    from headneck.studies.report import _call

    assert gc.get_freeze_count() == 0
    assert _call((_freeze_count_and_fail, (False,))) > 0  # frozen during the job
    assert gc.get_freeze_count() == 0
    with pytest.raises(ValueError, match="the job failed"):
        _call((_freeze_count_and_fail, (True,)))
    assert gc.get_freeze_count() == 0
    gc.freeze()  # a caller that froze its objects keeps them frozen
    try:
        before = gc.get_freeze_count()
        _call((_freeze_count_and_fail, (False,)))
        assert gc.get_freeze_count() >= before
    finally:
        gc.unfreeze()


def _figures_drawn(tmp_path, monkeypatch, scale):
    """Every study figure drawn from made-up values of magnitude ``scale`` (some negative): its figure."""
    from headneck.studies import figures as fm
    from headneck.studies.paper import STRAIN_MUSCLES, _TABLES

    drawn = []
    save = fm._save
    monkeypatch.setattr(fm, "_save", lambda fig, path, kind: drawn.append((path.name, fig)) or save(fig, path, kind))
    rng = np.random.default_rng(5)
    names = ["a_m_s2", "alpha", "GAMBIT", "F_neck", "M_neck", "NIC", "a_g", "GAMBIT_paper_reading"]
    cases = [{"case_id": f"{loc}_EM{em}_{typ}", "location": loc, "impact_type": typ, "eccentric_multiplier": em,
              **{n: float(rng.uniform(-0.2, 1.0) * scale) for n in names},
              **{f"strain[{m}]": float(rng.uniform(-0.2, 1.0) * scale) for m in STRAIN_MUSCLES.values()}}
             for loc in LOCATIONS for typ in TYPES for em in STRENGTHS]
    means = {t[0]: {g: {n: float(rng.uniform(0.0, 1.0) * scale) for n in names} for g in t[3]} for t in _TABLES}
    vcases = [{"impact_type": typ, "eccentric_multiplier": em, "HIC15": scale, "HIC36": 2 * scale}
              for typ in ("LVI", "HVI") for em in STRENGTHS]
    cases_dir = tmp_path / "cases"
    cases_dir.mkdir()
    for job in fm.figure_jobs(tmp_path, cases, means, cases_dir, vcases):
        fm.draw_figure(job)
    assert len(drawn) == 10 and all((tmp_path / name).is_file() for name, _ in drawn)
    return drawn


@pytest.mark.parametrize("scale", [0.001, 0.01, 3.0, 90000.0, 900000.0])
def test_every_figure_s_texts_lie_inside_it_and_off_the_other_panels(tmp_path, monkeypatch, scale):
    """The fixed margins (no tight_layout) leave room for every label: each text's box (tick labels, axis
    labels, titles, legends) within the canvas, and none of a panel's texts over another panel."""
    for name, fig in _figures_drawn(tmp_path, monkeypatch, scale):
        renderer = fig.canvas.get_renderer()
        canvas = fig.bbox
        panels = [ax.get_window_extent(renderer) for ax in fig.axes]
        for i, ax in enumerate(fig.axes):
            # the drawn tick labels with the axis label (an axis's box), the title, the legend, any text
            boxes = [(f"{a} axis", getattr(ax, f"{a}axis").get_tightbbox(renderer)) for a in "xy"]
            boxes += [(t.get_text(), t.get_window_extent(renderer)) for t in [ax.title, *ax.texts] if t.get_text()]
            boxes += [("legend", ax.get_legend().get_window_extent(renderer))] if ax.get_legend() else []
            for what, box in boxes:
                where = f"{name}: {what} at {box.bounds}"
                assert box.x0 >= canvas.x0 - 0.5 and box.x1 <= canvas.x1 + 0.5, where
                assert box.y0 >= canvas.y0 - 0.5 and box.y1 <= canvas.y1 + 0.5, where
                assert not any(box.overlaps(p) for j, p in enumerate(panels) if j != i), where
        for t in fig.texts:  # the suptitle
            box = t.get_window_extent(renderer)
            assert canvas.x0 <= box.x0 and box.x1 <= canvas.x1 and box.y1 <= canvas.y1, name
            assert not any(box.overlaps(p) for p in panels), name


def test_a_figure_s_file_holds_the_pixels_it_drew(tmp_path):
    """The PNG written at the figures' fast zlib level (figures._PNG) decodes to the canvas's pixels."""
    from PIL import Image

    from headneck.studies.figures import _PNG, _save

    assert _PNG["compress_level"] < 6  # not Pillow's default (else nothing here is new)
    fig, ax = _figure(1, 1, (10, 3.6))
    handles = _grouped_bars(ax, _cases(), "q", "q [-]")
    ax.legend(handles=handles, ncol=9, fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, 1.22))
    _save(fig, tmp_path / "f.png", "bars1")
    with Image.open(tmp_path / "f.png") as im:
        assert im.info.get("dpi") is not None and round(im.info["dpi"][0]) == _DPI
        assert np.array_equal(np.asarray(im.convert("RGBA")), np.asarray(fig.canvas.buffer_rgba()))


@pytest.mark.parametrize("scale", [0.001, 3.0, 900000.0])
def test_the_titles_and_empty_labels_placed_once_draw_what_matplotlib_s_automatic_placement_drew(
        tmp_path, monkeypatch, scale):
    """figures._title places a title once (y = 1, unless the y axis writes an offset text: 900000 here)
    and figures._fix_empty_labels fixes the position of the axes' empty labels: every figure's pixels are
    those with matplotlib's automatic placement at every draw."""
    from PIL import Image

    from headneck.studies import figures as fm

    for name in ("placed", "automatic"):
        (tmp_path / name).mkdir()
    placed = list(_figures_drawn(tmp_path / "placed", monkeypatch, scale))  # a copy: its _save stays patched
    titled = [ax for _, fig in placed for ax in fig.axes if ax.get_title()]
    assert len(titled) == 6 + 6 + 6 + 6 + 2  # Figs. 8-11 and 13
    offset = [bool(ax.yaxis.offsetText.get_text()) for ax in titled]  # as drawn
    assert [not ax._autotitlepos for ax in titled] == [not o for o in offset]  # placed once where no offset
    assert not any(offset) if scale == 3.0 else any(offset)
    monkeypatch.setattr(fm, "_title", lambda ax, text, **kw: ax.set_title(text, **kw))
    monkeypatch.setattr(fm, "_fix_empty_labels", lambda fig: None)
    automatic = _figures_drawn(tmp_path / "automatic", monkeypatch, scale)
    assert [n for n, _ in placed] == [n for n, _ in automatic]
    for name, _ in placed:
        with Image.open(tmp_path / "placed" / name) as a, Image.open(tmp_path / "automatic" / name) as b:
            assert np.array_equal(np.asarray(a), np.asarray(b)), name


def test_a_figure_drawn_on_a_kept_figure_is_the_figure_drawn_afresh(tmp_path, monkeypatch):
    """Figs. 4-7 and 9-11 are drawn on the last figure of their kind and shape that the process saved
    (figures._figure(kept=...)): after figures of other values (an offset text on the y axes at 900000,
    automatic titles there), each file's pixels are those of the figure drawn on new axes."""
    from PIL import Image

    from headneck.studies import figures as fm

    monkeypatch.setattr(fm, "_KEPT", {})
    scales = (3.0, 900000.0, 0.001)
    for i, scale in enumerate(scales):
        (tmp_path / f"kept{i}").mkdir()
        (tmp_path / f"new{i}").mkdir()
        kept = list(_figures_drawn(tmp_path / f"kept{i}", monkeypatch, scale))
        assert kept[2][1] is kept[0][1] and kept[3][1] is kept[1][1]  # Figs. 6 and 7 on Figs. 4 and 5's
        assert kept[6][1] is kept[5][1] and kept[7][1] is kept[5][1]  # Figs. 10 and 11 on Fig. 9's
        if i:  # Figs. 4, 5 and 9 on those of the pass before; Figs. 8, 12 and 13 on new ones
            assert [fig is first[k][1] for k, (_, fig) in enumerate(kept)] == [True] * 4 + [False] + [True] * 3 + [False] * 2
        else:
            first = kept
    monkeypatch.setattr(fm, "_KEPT_KINDS", ())  # every figure on new axes
    for i, scale in enumerate(scales):
        new = list(_figures_drawn(tmp_path / f"new{i}", monkeypatch, scale))
        assert len({id(fig) for _, fig in new}) == 10
        for name, _ in new:
            with Image.open(tmp_path / f"kept{i}" / name) as a, Image.open(tmp_path / f"new{i}" / name) as b:
                assert np.array_equal(np.asarray(a), np.asarray(b)), (scale, name)


@pytest.mark.parametrize("scale", [0.001, 3.0, 900000.0])
def test_the_bars_of_figs_9_to_11_and_13_draw_what_ax_bar_drew(tmp_path, monkeypatch, scale):
    """figures._bars adds the rectangles ax.bar added (without its per-bar data-limit updates): every
    figure's pixels are those with ax.bar and its legend (legend entries: lines, then bars), NaN heights
    included (the last group's, the first's: the validation figure's experiment column)."""
    from PIL import Image

    from headneck.studies import figures as fm
    from headneck.studies.paper import _TABLES

    def with_ax_bar(ax, x, heights, width, colour, label):
        ax.bar(x, heights, width, color=colour, label=label)
        return ax.containers[-1]

    def draw(name):
        (tmp_path / name).mkdir()
        files = [n for n, _ in _figures_drawn(tmp_path / name, monkeypatch, scale)]
        rng = np.random.default_rng(7)
        names = ["a_m_s2", "alpha", "GAMBIT", "F_neck", "M_neck", "NIC", "a_g", "GAMBIT_paper_reading"]
        for table in _TABLES:
            means = {g: {n: float(rng.uniform(0.0, 1.0) * scale) for n in names} for g in table[3]}
            means[table[3][-1]]["F_neck"] = np.nan  # the rightmost bar of a panel
            means[table[3][0]]["alpha"] = np.nan
            fm._average_figure(tmp_path / name / f"nan_{table[0]}.png", table, means)
            files.append(f"nan_{table[0]}.png")
        return files

    ours = draw("ours")
    monkeypatch.setattr(fm, "_bars", with_ax_bar)
    assert draw("ax_bar") == ours
    for name in ours:
        with Image.open(tmp_path / "ours" / name) as a, Image.open(tmp_path / "ax_bar" / name) as b:
            assert np.array_equal(np.asarray(a), np.asarray(b)), name


def test_a_kept_figure_places_a_label_its_previous_figure_left_empty_as_a_new_figure_does(tmp_path, monkeypatch):
    """figures._emptied gives the axes back matplotlib's automatic label placement, which
    figures._fix_empty_labels turned off for the labels the saved figure left empty (the reviewer's F2)."""
    from headneck.studies import figures

    monkeypatch.setattr(figures, "_KEPT", {})  # no figure kept by an earlier test (their tick settings)

    fig, axes = figures._figure(2, 3, (14, 7.5), kept="average")
    figures._save(fig, tmp_path / "first.png", "average")  # every label empty: all pinned to the edge
    again, axes_again = figures._figure(2, 3, (14, 7.5), kept="average")
    assert again is fig  # drawn on the kept figure
    fresh, axes_fresh = figures._figure(2, 3, (14, 7.5))
    for f, ax in ((again, axes_again[0, 0]), (fresh, axes_fresh[0, 0])):
        ax.plot([0.0, 1.0], [0.0, 2.0e3])
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("force [N]")
        f.subplots_adjust(**figures._MARGINS["average"])
        f.canvas.draw()
    for label in ("xaxis", "yaxis"):
        kept_pos = getattr(axes_again[0, 0], label).label.get_window_extent()
        fresh_pos = getattr(axes_fresh[0, 0], label).label.get_window_extent()
        assert np.allclose(kept_pos.get_points(), fresh_pos.get_points())


def test_an_empty_panel_on_a_kept_figure_shows_a_new_axes_view(tmp_path, monkeypatch):
    """A panel of a kept figure on which the next figure draws nothing finite (a quantity NaN in every
    case, two locations missing) shows what a new axes shows, not the previous figure's limits (the
    reviewer's F0: figures._emptied resets the view limits)."""
    from PIL import Image

    from headneck.studies import figures as fm

    monkeypatch.setattr(fm, "_KEPT", {})
    names = ["a_m_s2", "alpha", "GAMBIT", "F_neck", "M_neck", "NIC", "a_g", "GAMBIT_paper_reading"]

    def cases(scale, seed, drop=(), nan=()):
        rng = np.random.default_rng(seed)
        return [{"case_id": f"{loc}_EM{em}_{typ}", "location": loc, "impact_type": typ, "eccentric_multiplier": em,
                 **{n: np.nan if n in nan else float(rng.uniform(-0.3, 1.0) * scale) for n in names}}
                for loc in LOCATIONS if loc not in drop for typ in TYPES for em in STRENGTHS]

    def draw(tag, cs):
        for name, panels in fm._BAR_FIGURES:
            fm._bar_figure(tmp_path / f"{tag}_{name}", cs, panels)

    draw("previous", cases(900000.0, 1))  # kept: large values, every location
    second = cases(0.002, 2, drop=("PLE", "ALE"), nan=("alpha", "NIC"))
    draw("kept", second)
    monkeypatch.setattr(fm, "_KEPT_KINDS", ())
    draw("new", second)
    for name, _ in fm._BAR_FIGURES:
        with Image.open(tmp_path / f"kept_{name}") as a, Image.open(tmp_path / f"new_{name}") as b:
            assert np.array_equal(np.asarray(a), np.asarray(b)), name

"""compare.reproduce from synthetic profiles: steady runs fitted, unsteady ones flagged, eq. (13),
every figure path, and the results tables."""

import json
import math
import pathlib

import numpy as np
import pytest
import xarray as xr
from scipy.special import erf

from compare import reproduce as R
from compare.figures import fig3_com, fig4_profiles, fig6_peclet
from compare.presets import Preset, get_preset, preset_names
from continuum import steady_profile

DEPTH = 10.0


def synthetic_profiles(ratio, peclet, *, phi0=0.5, nt=64, t_end=320.0, drift=0.0, seed=0):
    """(t, z) profiles of a flow on 0 <= z <= 10 whose phi is eq. (7) plus noise.

    Volume fraction 0.58 with smooth edges, density = volume fraction * 6/pi, stress_zz the
    weight above; the centres of mass relax to their steady heights by t ~ 40 (plus
    ``drift`` per unit time, and noise).
    """
    rng = np.random.default_rng(seed)
    z = np.round(np.arange(-3.0, DEPTH + 4.0, 0.1), 10)
    t = np.linspace(0.0, t_end, nt)
    edge = 0.5 * (1 + erf(z / 0.5)) * 0.5 * (1 - erf((z - DEPTH) / 0.5))
    zhat = np.clip(z / DEPTH, 0, 1)
    phi = steady_profile(zhat, phi0, peclet)
    vol = 0.58 * edge
    dens = vol * 6 / np.pi
    dz = 0.1
    stress = np.cos(np.radians(25)) * np.cumsum(dens[::-1])[::-1] * dz
    noise = lambda: 1 + 0.01 * rng.standard_normal((nt, z.size))  # noqa: E731
    relax = np.exp(-t / 10.0)
    ds = xr.Dataset(
        {"volume_small": (("t", "z"), (vol * phi)[None] * noise()),
         "volume_large": (("t", "z"), (vol * (1 - phi))[None] * noise()),
         "density": (("t", "z"), dens[None] * noise()),
         "stress_zz": (("t", "z"), stress[None] * noise()),
         "com_small": ("t", 3.0 + 1.0 * relax + drift * t + 0.02 * rng.standard_normal(nt)),
         "com_large": ("t", 7.0 - 1.0 * relax - drift * t + 0.02 * rng.standard_normal(nt)),
         "com_all": ("t", 5.0 + 0.02 * rng.standard_normal(nt))},
        coords={"t": t, "z": z},
        attrs={"size_ratio": float(ratio), "width": 0.5, "dz": dz},
    )
    ds["volume"] = ds.volume_small + ds.volume_large
    ds["phi"] = ds.volume_small / ds.volume.where(ds.volume > 1e-6)
    return ds


@pytest.fixture(scope="module")
def preset():
    return get_preset("quick").replace(ratios=(1.1, 1.5, 2.0), snapshot_ratios=(1.1, 2.0),
                                       com_ratios=(1.1, 1.4, 2.0), fractions_ratio=1.6)


def saturation(r, p_max=7.35, k=5.21):
    return p_max * (1 - np.exp(-k * (np.asarray(r) - 1)))


@pytest.fixture(scope="module")
def analyses(preset):
    out = {}
    for i, r in enumerate((1.1, 1.5, 2.0)):
        out[r] = R.analyse_profiles(synthetic_profiles(r, float(saturation(r)), seed=i), preset, name=f"ratio{r}")
    return out


def test_steady_run_is_fitted(analyses):
    a = analyses[2.0]
    row = a.row
    assert row["status"] == "ok" and row["steady"] and row["fitted"]
    assert row["peclet"] == pytest.approx(float(saturation(2.0)), rel=0.15)
    assert row["peclet_ci_low"] <= row["peclet"] <= row["peclet_ci_high"]
    assert np.isfinite(row["peclet_dense"]) and row["phi0"] == pytest.approx(0.5, abs=0.05)
    assert 0 < row["steady_time"] < 320 and row["window_end"] == pytest.approx(320)
    assert row["base"] == pytest.approx(0.0, abs=0.5) and row["surface"] == pytest.approx(DEPTH, abs=0.7)
    assert row["base"] < row["dense_surface"] <= row["surface"]


def test_unsteady_run_is_flagged_not_fitted(preset):
    ds = synthetic_profiles(1.3, 4.0, drift=0.01)  # the centres of mass keep moving
    a = R.analyse_profiles(ds, preset)
    assert a.row["status"] == "not steady" and not a.row["steady"] and not a.row["fitted"]
    assert math.isnan(a.row["peclet"]) and math.isnan(a.row["steady_time"])
    assert "not steady" in a.row["note"]
    assert np.isfinite(a.row["base"]) and np.isfinite(a.row["surface"])  # bounds still reported
    forced = R.analyse_profiles(ds, preset, fit_unsteady=True)
    assert forced.row["status"] == "not steady, fitted" and np.isfinite(forced.row["peclet"])
    assert not forced.row["steady"]
    assert R.fit_saturation_rows([forced.row] * 3)["n_ratios"] == 0  # never in eq. (13)


def test_too_short_a_run_cannot_be_judged(preset):
    a = R.analyse_profiles(synthetic_profiles(1.5, 5.0, nt=10), preset)
    assert a.row["status"] == "not steady" and "cannot judge" in a.row["note"]


def test_fixed_window_before_steady_is_flagged(preset):
    ds = synthetic_profiles(1.5, 5.0)
    a = R.analyse_profiles(ds, preset.replace(window=(0.0, 320.0)))
    assert not a.row["steady"] and a.row["window_start"] == 0.0


def test_saturation_fit_recovers_eq13():
    r = np.round(np.arange(1.1, 2.01, 0.1), 1)
    rows = []
    for x in r:
        row = R._empty_row(x)
        p = float(saturation(x))
        row.update(steady=True, peclet=p, peclet_ci_low=p - 0.3, peclet_ci_high=p + 0.3)
        rows.append(row)
    sat = R.fit_saturation_rows(rows)
    assert sat["P_max"] == pytest.approx(7.35, rel=1e-3) and sat["k"] == pytest.approx(5.21, rel=1e-3)
    assert sat["P_max_ci95"][0] <= 7.35 <= sat["P_max_ci95"][1] and sat["weighted"]
    assert "need 3" in R.fit_saturation_rows(rows[:2])["note"]


def test_saturation_weights_come_from_the_standard_errors():
    # one point far off with a tiny standard error but a wide (few-block t) interval: the
    # standard errors must decide the weights, so the fit bends to that point
    r = np.array([1.2, 1.4, 1.6, 1.8, 2.0])
    rows = []
    for x in r:
        row = R._empty_row(x)
        p = float(saturation(x)) + (1.0 if x == 1.6 else 0.0)
        se = 0.01 if x == 1.6 else 0.3
        row.update(steady=True, peclet=p, peclet_ci_low=p - 2.0, peclet_ci_high=p + 2.0, peclet_stderr=se)
        rows.append(row)
    sat = R.fit_saturation_rows(rows)
    assert sat["weights_from"] == "stderr"
    fitted_16 = sat["P_max"] * (1 - math.exp(-sat["k"] * 0.6))   # eq. (13) at d_l / d_s = 1.6
    assert abs(fitted_16 - rows[2]["peclet"]) < 0.1
    for row in rows:
        row["peclet_stderr"] = math.nan   # without them: the intervals
    assert R.fit_saturation_rows(rows)["weights_from"] == "ci95"


def test_every_figure_from_synthetic_analyses(tmp_path, analyses, preset, monkeypatch):
    drawn = {}
    for mod in (fig3_com, fig4_profiles, fig6_peclet):
        orig = mod.plot

        def wrapper(*a, _orig=orig, _name=mod.NAME, **k):
            fig = _orig(*a, **k)
            drawn[_name] = (fig, a, k)
            return fig
        monkeypatch.setattr(mod, "plot", wrapper)
    rows = [a.row for a in analyses.values()]
    sat = R.fit_saturation_rows(rows)
    status = R.write_figures(analyses, preset, tmp_path, saturation=sat, render=False, echo=lambda s: None)
    assert status["fig2_snapshots"].startswith("skipped")
    for name in ("fig3_com", "fig4_profiles", "fig5_volume_fractions", "fig6_peclet"):
        assert status[name] == "ok", status
        assert (tmp_path / f"{name}.png").stat().st_size > 0 and (tmp_path / f"{name}.pdf").exists()
    fig, args, _ = drawn["fig3_com"]
    assert sorted(args[0]) == [1.1, 1.5, 2.0]  # 1.4 falls back to the nearest run, 1.5
    assert len(fig.axes) >= 3 and all(len(ax.lines) >= 3 for ax in fig.axes[:3])
    fig, args, _ = drawn["fig4_profiles"]
    assert sorted(args[0]) == [1.1, 1.5, 2.0]
    assert sum(ax.get_visible() for ax in fig.axes) == 3
    fig, args, kw = drawn["fig6_peclet"]
    np.testing.assert_allclose(args[0]["size_ratio"], [1.1, 1.5, 2.0])
    assert kw["fit"] == (sat["P_max"], sat["k"])
    labels = [ln.get_label() for ln in fig.axes[0].lines]
    assert any(lab.startswith("eq. (13)") for lab in labels) and any(lab.startswith("paper") for lab in labels)


def test_figures_skip_without_fitted_runs(tmp_path, preset):
    row = R._empty_row(1.5)
    status = R.write_figures({1.5: R.RunAnalysis(row=row)}, preset, tmp_path, render=True,
                             echo=lambda s: None)
    assert all(v.startswith("skipped") for v in status.values()), status


def test_results_table_and_json(tmp_path, analyses):
    rows = [a.row for a in analyses.values()]
    frame = R.write_table(rows, tmp_path / "results.csv")
    import pandas as pd

    back = pd.read_csv(tmp_path / "results.csv")
    assert tuple(back.columns[:10]) == R.RESULT_COLUMNS
    assert len(back) == 3 and list(back.size_ratio) == [1.1, 1.5, 2.0]
    assert list(frame.columns) == list(back.columns)
    R._write_json({"a": math.nan, "b": np.float64(2.0), "c": np.array([1, 2]), "d": np.bool_(True)},
                  tmp_path / "x.json")
    assert json.loads((tmp_path / "x.json").read_text()) == {"a": None, "b": 2.0, "c": [1, 2], "d": True}
    lead = R.write_table([{**rows[0], "contact.mu": 0.3}], tmp_path / "s.csv", leading=("contact.mu", "size_ratio"))
    assert list(lead.columns[:3]) == ["contact.mu", "size_ratio", "peclet"]


def test_presets():
    q = get_preset("depth10")   # quick until 2026-12-24: the base the depth presets derive from
    assert not q.provisional and q.ratios == (1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0)
    # issue 7's first choice (docs/trade.md): the caption law at t_c 0.02, dt = t_c/10, runs long enough to be steady
    assert q.base.contact.r_c == 0.6 and q.base.contact.mu == 0.5 and q.base.contact.t_c == 0.02
    assert q.base.time.dt_over_tc == 0.1
    assert q.scene(1.1).time.t_end == 4000.0 and q.scene(2.0).time.t_end == 1000.0
    assert get_preset("paper").provisional and get_preset("paper-as-run").provisional
    names = list(q.scenes())
    assert names[0] == "ratio1.1" and names[-1] == "ratio2.0"
    assert q.scene(1.3).particles.size_ratio == 1.3 and q.scene(1.3).box == q.base.box
    for name in ("paper", "paper-as-run"):
        p = get_preset(name)
        assert p.base.box.length == pytest.approx(83.333, abs=0.01) and p.base.particles.n_small == 5000
    assert get_preset("paper").base.contact.t_c == 0.005
    assert get_preset("paper_as_run").base.contact.mu == 0.8
    # the paper's depth in depth10's chute, with the long runs' lengths (docs/trade.md)
    deep = get_preset("paper-depth")
    assert not deep.provisional and deep.base.particles.n_small == 600 and deep.base.box == q.base.box
    assert deep.base.contact == q.base.contact and deep.base.time.dt_over_tc == 0.1
    assert deep.scene(2.0).time.t_end == 3000.0 and deep.scene(1.1).time.t_end == 8000.0
    for name in ("paper", "paper-as-run", "paper-depth-box20"):
        assert get_preset(name).t_end_by_ratio == deep.t_end_by_ratio
    # the same chute and depth in a box twice as long (docs/trade.md)
    box20 = get_preset("paper-depth-box20")
    assert box20.base.box.length == 20.0 and box20.base.box.width == deep.base.box.width
    assert box20.base.particles.n_small == 2 * deep.base.particles.n_small
    assert box20.base.replace(box={"length": 10.0}, particles={"n_small": 600}) == deep.base
    # depth10's chute 14 d_s deep in the 20 d_s box, depth10's run lengths and extension (docs/trade.md)
    d14 = get_preset("depth14-box20")
    assert d14.base.replace(box={"length": 10.0}, particles={"n_small": 270}, time={"output_interval": 2.5}) == q.base
    assert d14.base.time.output_interval == 5.0   # half depth10's snapshots (docs/trade.md)
    assert d14.t_end_by_ratio == q.t_end_by_ratio and d14.extend == 1 and not d14.provisional
    # the same chute ~17.5 d_s deep (1000 small), where 14 d_s reads high towards 2.0 (docs/trade.md)
    d18 = get_preset("depth18-box20")
    assert d18.base.replace(particles={"n_small": 800}) == d14.base and d18.base.particles.n_small == 1000
    assert d18.t_end_by_ratio == q.t_end_by_ratio and d18.extend == 1 and not d18.provisional
    # and at t_c 0.01 (the caption's law, stiff enough: docs/trade.md), its k_n and gamma_n
    # derived anew (eq. 2), dt = t_c/10 as before, and the scenes the sweep measured it with
    stiff = get_preset("depth18-box20-tc01")
    assert stiff.base.replace(contact={"t_c": 0.02}) == d18.base and stiff.base.contact.t_c == 0.01
    assert stiff.base.contact.k_n == pytest.approx(4.0 * d18.base.contact.k_n)
    assert stiff.base.dt == pytest.approx(d18.base.dt / 2.0)
    # its lengths: at least 1.5x depth10's at every ratio (the stiffer flow creeps longer)
    assert all(stiff.scene(r).time.t_end >= 1.5 * q.scene(r).time.t_end for r in stiff.ratios)
    assert stiff.extend == 1 and not stiff.provisional
    from compare.sweep import scene_key
    from compare.sweep_spec import load_spec
    swept = load_spec((pathlib.Path(__file__).parent.parent / "docs" / "sweeps" / "depth18_tc01.toml").read_text()).scenes()
    assert sorted(swept.values(), key=scene_key) == sorted(stiff.scenes().values(), key=scene_key)
    # the runs measured first at depth10's lengths (depth18-box20 at t_c 0.01) are the same runs
    first = {scene_key(d18.scene(r).replace(contact={"t_c": 0.01})) for r in d18.ratios}
    assert first == {scene_key(s) for s in swept.values()}
    from compare.cli import PRESETS as CLI_PRESETS
    assert CLI_PRESETS == preset_names()   # the command's choices are the presets
    with pytest.raises(ValueError, match="preset = 'fast'"):
        get_preset("fast")
    with pytest.raises(ValueError, match="preset = 'depth14': renamed 'quick' on 2026-12-24"):
        get_preset("depth14")
    with pytest.raises(ValueError, match="particles.size_ratio"):
        Preset("bad", q.base, ratios=(5.0,))
    # quick and depth10 extend their creeping runs once by default; the long presets do not
    assert q.extend == get_preset("quick").extend == 1
    assert all(get_preset(n).extend == 0 for n in ("paper-depth", "paper-depth-box20", "paper"))
    with pytest.raises(ValueError, match="preset.extend"):
        q.replace(extend=-1)
    assert json.dumps(R._jsonable(q.to_dict()))


def test_per_ratio_run_length():
    p = get_preset("quick").replace(t_end_by_ratio={1.1: 800.0, 1.2: 600.0})
    assert p.scene(1.1).time.t_end == 800.0 and p.scene(1.2).time.t_end == 600.0
    assert p.scene(2.0).time.t_end == p.base.time.t_end
    assert p.scenes()["ratio1.1"].time.t_end == 800.0
    assert p.to_dict()["t_end_by_ratio"] == {"1.1": 800.0, "1.2": 600.0}
    assert p.replace(ratios=(1.1, 2.0)).t_end_by_ratio == {1.1: 800.0}   # lengths of dropped ratios go
    with pytest.raises(ValueError, match=r"t_end_by_ratio: size ratio 3\.3 is not one of"):
        p.replace(t_end_by_ratio={3.3: 800.0})
    with pytest.raises(ValueError, match=r"t_end_by_ratio\[1\.1\]: time\.t_end = -5"):
        p.replace(t_end_by_ratio={1.1: -5.0})


def test_arrested_flow_is_flagged(preset):
    ds = synthetic_profiles(1.5, 5.0)
    ds["velocity_x"] = xr.zeros_like(ds.density)  # a pile at rest: still centres of mass
    a = R.analyse_profiles(ds, preset)
    assert a.row["status"] == "arrested" and not a.row["steady"] and math.isnan(a.row["peclet"])
    assert a.row["velocity"] == 0 and "arrested" in a.row["note"]
    ds["velocity_x"] = xr.ones_like(ds.density)
    b = R.analyse_profiles(ds, preset)
    assert b.row["status"] == "ok" and b.row["velocity"] == pytest.approx(1.0)


def test_slow_flow_still_starting_is_not_steady_not_arrested(preset):
    """Slow and centres of mass still moving: a flow starting, which a longer run may settle."""
    ds = synthetic_profiles(1.3, 4.0, drift=0.01)
    ds["velocity_x"] = xr.full_like(ds.density, 0.01)
    a = R.analyse_profiles(ds, preset)
    assert a.row["status"] == "not steady" and "still starting or stopping" in a.row["note"]
    assert R.needs_longer(a.row)


def test_peclet_tolerance_in_the_preset_sets_the_com_tolerance(preset):
    """``steady = {..., "peclet_tolerance": 0.1}`` replaces the default tolerance (10 % of the
    centre-of-mass gap) by the centre-of-mass shift of 10 % in P_s (eq. 7, from the run's gap
    and depth over its last half; compare.steady.peclet_tolerance)."""
    from compare.bounds import flow_bounds
    from compare.steady import peclet_tolerance, steady_keywords
    from dem.profiles import time_average

    ds = synthetic_profiles(2.0, 3.0, nt=160, t_end=800.0)   # gap 4 d_s over ~10 d_s
    b = flow_bounds(time_average(ds, 400.0, 800.0), kappa=preset.kappa)
    plain = R.analyse_profiles(ds, preset)
    assert plain.steady.steady and plain.steady.tolerance == pytest.approx(0.4, rel=0.1)
    for rel in (0.1, 0.3):
        strict = R.analyse_profiles(ds, preset.replace(steady={**preset.steady, "peclet_tolerance": rel}))
        expect, p = peclet_tolerance(float((ds.com_large - ds.com_small)[80:].mean()), float(b.s_f - b.b),
                                     rel_peclet=rel)
        assert 5 < p < 10 and strict.steady.tolerance == pytest.approx(expect, rel=1e-9)
        assert f"within {strict.steady.tolerance:g}" in strict.row["note"]
    assert 0.1 <= steady_keywords(ds, {"peclet_tolerance": 0.1}, kappa=preset.kappa)["tolerance"] < 0.2


def _creeping(ratio, p_start, p_end, seed=0):
    """synthetic_profiles whose P_s rises linearly from p_start to p_end over the run while the
    centres of mass stay put (the creep the steady test cannot see)."""
    ds = synthetic_profiles(ratio, p_start, seed=seed)
    zhat = np.clip(ds.z.values / DEPTH, 0, 1)
    vol = (ds.volume_small + ds.volume_large).values
    p = np.linspace(p_start, p_end, ds.sizes["t"])
    phi = np.stack([steady_profile(zhat, 0.5, q) for q in p])
    ds["volume_small"] = (("t", "z"), vol * phi)
    ds["volume_large"] = (("t", "z"), vol * (1 - phi))
    ds["volume"] = ds.volume_small + ds.volume_large
    ds["phi"] = ds.volume_small / ds.volume.where(ds.volume > 1e-6)
    return ds


def test_the_window_halves_flag_a_creeping_profile(preset, analyses):
    steady = analyses[2.0].row
    assert np.isfinite(steady["peclet_halves_z"]) and abs(steady["peclet_halves_z"]) < R.HALVES_Z_NOTE
    assert "creeping" not in steady["note"]
    a = R.analyse_profiles(_creeping(2.0, 5.0, 8.0), preset)
    assert a.row["status"] == "ok"                       # the centres of mass are steady ...
    assert a.row["peclet_halves_z"] < -R.HALVES_Z_NOTE   # ... but the second half's P_s is higher
    assert "creeping" in a.row["note"]


def test_a_window_short_for_the_flow_s_memory_asks_for_a_longer_run(preset, analyses):
    """Centres of mass steady within the tolerance but swinging slowly (period 300 in a run of
    800): the window holds two blocks of two correlation times, an interval on one degree of
    freedom, so the run is carried further; the same swing a third smaller keeps five."""
    assert analyses[2.0].row["peclet_blocks"] == preset.n_blocks and not R.needs_longer(analyses[2.0].row)
    rows = {}
    for amp in (0.1, 0.15):
        ds = synthetic_profiles(2.0, 5.0, nt=160, t_end=800.0)
        swing = amp * np.sin(2 * np.pi * ds.t.values / 300.0)
        ds["com_small"] = ds.com_small + swing
        ds["com_large"] = ds.com_large - swing
        rows[amp] = R.analyse_profiles(ds, preset).row
    assert all(r["status"] == "ok" and r["steady"] for r in rows.values())
    assert rows[0.1]["peclet_blocks"] == 5 and not R.needs_longer(rows[0.1])
    assert rows[0.15]["peclet_blocks"] == 2 < R.MIN_INTERVAL_BLOCKS and R.needs_longer(rows[0.15])
    assert "rests on 2 blocks" in rows[0.15]["note"] and "rests on" not in rows[0.1]["note"]
    assert "2 independent blocks" in R._row_text(rows[0.15])


def test_saturation_by_fits_eq13_per_series():
    from compare.figures.fig6_peclet import saturation

    rows = []
    for mu, p_max in ((0.3, 6.0), (0.5, 9.0)):
        for r in (1.1, 1.3, 1.5, 1.7, 2.0):
            p = float(saturation(r, p_max, 4.0))
            rows.append({"contact.mu": mu, "size_ratio": r, "peclet": p, "peclet_stderr": 0.05 * p,
                         "peclet_ci_low": 0.9 * p, "peclet_ci_high": 1.1 * p, "steady": True})
    rows.append({"contact.mu": 0.8, "size_ratio": 1.5, "peclet": 5.0, "peclet_stderr": 0.2,
                 "peclet_ci_low": 4.6, "peclet_ci_high": 5.4, "steady": True})
    out = R.saturation_by(rows, ["contact.mu"])
    assert [s["series"] for s in out] == [{"contact.mu": 0.3}, {"contact.mu": 0.5}, {"contact.mu": 0.8}]
    assert out[0]["P_max"] == pytest.approx(6.0, rel=1e-6) and out[1]["P_max"] == pytest.approx(9.0, rel=1e-6)
    assert out[0]["k"] == pytest.approx(4.0, rel=1e-6) and out[0]["n_ratios"] == 5
    assert "P_max" not in out[2] and "need 3" in out[2]["note"]
    assert "mu = 0.3: P_max = 6" in R._describe_saturation(out[0])
    assert R._describe_saturation(out[2]).endswith("need 3")


def test_quick_is_depth10_14_d_s_deep_with_a_longer_run_at_1_1():
    """quick (docs/trade.md, "The caption's law carried once more"; measured as depth14):
    depth10's chute with 400 small particles, depth10's lengths but 6000 at 1.1, its one
    extension, and the default of segcal reproduce and segcal sweep."""
    q, d = get_preset("depth10"), get_preset("quick")
    assert d.base.replace(particles={"n_small": 270}) == q.base and d.base.particles.n_small == 400
    assert d.scene(1.1).time.t_end == 6000.0
    assert all(d.scene(r).time.t_end == q.scene(r).time.t_end for r in q.ratios if r != 1.1)
    assert d.extend == q.extend == 1 and not d.provisional
    assert d.width == q.width and d.steady == q.steady and d.n_blocks == q.n_blocks
    import inspect

    from compare.sweep_spec import parse_spec
    assert inspect.signature(R.reproduce).parameters["preset"].default == "quick"
    assert parse_spec({"sweep": {"size_ratio": [1.5]}}).preset.name == "quick"
    # the scenes measured as docs/sweeps/quick_depth14.toml (keys leave t_end out)
    from compare.sweep import scene_key
    from compare.sweep_spec import load_spec

    path = pathlib.Path(__file__).parent.parent / "docs" / "sweeps" / "quick_depth14.toml"
    swept = load_spec(path).scenes()
    assert [scene_key(s) for s in swept.values()] == [scene_key(s) for s in d.scenes().values()]

"""Each figure from tiny synthetic inputs: PNG + PDF written, data drawn match the inputs."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from compare.figures import fig2_snapshots, fig3_com, fig4_profiles, fig5_volume_fractions, fig6_peclet, sweep_peclet
from compare.figures.fig6_peclet import saturation
from continuum import steady_profile


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _assert_written(out_dir, name):
    for ext in ("png", "pdf"):
        path = out_dir / f"{name}.{ext}"
        assert path.exists() and path.stat().st_size > 1000, path


def _solid_lines(ax):
    return [line for line in ax.get_lines() if line.get_linestyle() == "-"]


# ----------------------------------------------------------------------------- Fig. 2
def test_fig2_grid_holds_the_images(tmp_path):
    rng = np.random.default_rng(0)
    images = {(r, t): rng.integers(0, 255, (20, 40, 3), dtype=np.uint8)
              for r in (1.1, 2.0) for t in (1.0, 5.0, 60.0)}
    fig = fig2_snapshots.plot(images, out_dir=tmp_path)
    _assert_written(tmp_path, "fig2_snapshots")
    assert len(fig.axes) == 6
    for k, (r, t) in enumerate(sorted(images)):
        (shown,) = fig.axes[k].get_images()
        np.testing.assert_array_equal(shown.get_array(), images[(r, t)])
    assert fig.axes[0].get_title() == "t = 1" and fig.axes[2].get_title() == "t = 60"
    assert "2" in fig.axes[3].get_ylabel()


def test_fig2_missing_panel_is_empty_and_render_images_renders(tmp_path):
    snap = dict(positions=[[1.0, 1.0, 1.0], [3.0, 1.0, 2.5]], diameters=[1.0, 2.0],
                small=np.array([True, False]), box=(5.0, 2.0, 4.0))
    images = fig2_snapshots.render_images({(1.5, 1.0): snap}, window_size=(64, 48))
    assert images[(1.5, 1.0)].shape == (48, 64, 3)
    images[(2.0, 5.0)] = images[(1.5, 1.0)]
    fig = fig2_snapshots.plot(images)
    assert [len(ax.get_images()) for ax in fig.axes] == [1, 0, 0, 1]


def test_fig2_render_images_from_a_dem_snapshot():
    from types import SimpleNamespace

    snap = SimpleNamespace(positions=np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 2.5], [2.0, 1.0, 0.0]]),
                           diameters=np.array([1.0, 2.0, 1.0]), species=np.array([0, 1, 2]),
                           small=np.array([True, False, False]), fixed=np.array([False, False, True]),
                           box_length=5.0, box_width=2.0, inclination=25.0)
    images = fig2_snapshots.render_images({(2.0, 1.0): snap}, window_size=(64, 48), style="points")
    assert images[(2.0, 1.0)].shape == (48, 64, 3) and images[(2.0, 1.0)].std() > 0


def test_fig2_bad_input():
    with pytest.raises(ValueError, match="images"):
        fig2_snapshots.plot({})
    with pytest.raises(ValueError, match="images"):
        fig2_snapshots.plot({(1.5, 1.0): np.zeros((4, 4))})
    with pytest.raises(ValueError, match="size ratio"):
        fig2_snapshots.plot({(0.5, 1.0): np.zeros((4, 4, 3))})


# ----------------------------------------------------------------------------- Fig. 3
def test_fig3_three_curves_per_ratio(tmp_path):
    t = np.linspace(0.0, 100.0, 11)
    com = {r: {"t": t, "small": 0.5 - 0.01 * r * t / 100, "large": 0.5 + 0.02 * r * t / 100,
               "all": np.full_like(t, 0.5)} for r in (2.0, 1.1, 1.3)}
    fig = fig3_com.plot(com, steady_time={1.1: 50.0}, average=(90, 100), out_dir=tmp_path)
    _assert_written(tmp_path, "fig3_com")
    assert len(fig.axes) == 3
    for ax, r in zip(fig.axes, (1.1, 1.3, 2.0)):
        lines = _solid_lines(ax)
        assert len(lines) == 3
        for line, species in zip(lines, ("small", "large", "all")):
            np.testing.assert_allclose(line.get_xdata(), t)
            np.testing.assert_allclose(line.get_ydata(), com[r][species])
        assert ax.get_xlim() == (0.0, 100.0)
    assert len(fig.axes[0].get_lines()) == 4  # steady-time marker only where given


def test_fig3_accepts_a_dataset():
    xr = pytest.importorskip("xarray")
    t = np.linspace(0, 10, 5)
    ds = xr.Dataset({s: ("t", np.linspace(0.4, 0.6, 5)) for s in ("small", "large", "all")},
                    coords={"t": t})
    fig = fig3_com.plot({1.5: ds})
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_xdata(), t)


def test_fig3_bad_input():
    with pytest.raises(ValueError, match="small"):
        fig3_com.plot({1.5: {"t": [0, 1], "large": [0, 1], "all": [0, 1]}})
    with pytest.raises(ValueError, match="same length"):
        fig3_com.plot({1.5: {"t": [0, 1, 2], "small": [0, 1], "large": [0, 1], "all": [0, 1]}})
    with pytest.raises(ValueError, match="average"):
        fig3_com.plot({1.5: {"t": [0, 1], "small": [0, 1], "large": [0, 1], "all": [0, 1]}},
                      average=(5, 1))


# ----------------------------------------------------------------------------- Fig. 4
def test_fig4_data_fit_and_band(tmp_path):
    zhat = np.linspace(0, 1, 21)
    profiles = {r: {"zhat": zhat, "phi": steady_profile(zhat, 0.5, p), "peclet": p,
                    "ci95": (p - 0.5, p + 0.5), "phi0": 0.5}
                for r, p in ((1.1, 2.8), (1.5, 6.8), (2.0, 7.3))}
    profiles[1.3] = {"zhat": zhat, "phi": steady_profile(zhat, 0.4, 5.0), "peclet": 5.0,
                     "phi0": 0.4}  # no CI: no band
    fig = fig4_profiles.plot(profiles, out_dir=tmp_path)
    _assert_written(tmp_path, "fig4_profiles")
    assert len(fig.axes) == 4
    for ax, r in zip(fig.axes, (1.1, 1.3, 1.5, 2.0)):
        rec = profiles[r]
        lines = ax.get_lines()
        assert len(lines) == (2 if r == 1.3 else 4)
        np.testing.assert_allclose(lines[0].get_xdata(), rec["phi"])
        np.testing.assert_allclose(lines[0].get_ydata(), zhat)
        z_model = lines[1].get_ydata()
        np.testing.assert_allclose(lines[1].get_xdata(),
                                   steady_profile(z_model, rec["phi0"], rec["peclet"]))
        if r != 1.3:  # the band brackets the fit and is drawn at the CI ends
            lo, hi = lines[2].get_xdata(), lines[3].get_xdata()
            assert np.all(lo <= lines[1].get_xdata() + 1e-12)
            assert np.all(hi >= lines[1].get_xdata() - 1e-12)
            ends = np.sort([steady_profile(z_model, 0.5, rec["peclet"] + d) for d in (-0.5, 0.5)], axis=0)
            np.testing.assert_allclose(lo, ends[0])
            np.testing.assert_allclose(hi, ends[1])
        assert ax.get_xlim() == (0.0, 1.0) and ax.get_ylim() == (0.0, 1.0)


def test_fig4_fit_as_an_object():
    from types import SimpleNamespace

    zhat = np.linspace(0, 1, 11)
    fit = SimpleNamespace(peclet=4.0, ci95=(3.5, 4.5), phi0=0.5, residuals=np.zeros(11))
    fig = fig4_profiles.plot({1.4: {"zhat": zhat, "phi": steady_profile(zhat, 0.5, 4.0), "fit": fit}})
    lines = fig.axes[0].get_lines()
    assert len(lines) == 4
    np.testing.assert_allclose(lines[1].get_xdata(), steady_profile(lines[1].get_ydata(), 0.5, 4.0))


def test_fig4_ci_forms():
    rec = {"peclet": 5.0, "ci95": 0.5}
    assert fig4_profiles.confidence_interval(rec) == (4.5, 5.5)
    assert fig4_profiles.confidence_interval({"peclet": 1.0, "ci95": (-1.0, 2.0)}) == (0.0, 2.0)
    assert fig4_profiles.confidence_interval(
        {"peclet": 5.0, "peclet_ci_low": 4.0, "peclet_ci_high": 6.0}) == (4.0, 6.0)
    assert fig4_profiles.confidence_interval({"peclet": 5.0}) is None


def test_fig4_bad_input():
    ok = {"zhat": [0, 1], "phi": [1, 0], "peclet": 3.0, "phi0": 0.5}
    with pytest.raises(ValueError, match="phi0"):
        fig4_profiles.plot({1.5: {**ok, "phi0": 1.5}})
    with pytest.raises(ValueError, match="peclet"):
        fig4_profiles.plot({1.5: {**ok, "peclet": -1.0}})
    with pytest.raises(ValueError, match="bracket"):
        fig4_profiles.plot({1.5: {**ok, "ci95": (4.0, 5.0)}})
    with pytest.raises(ValueError, match="profiles"):
        fig4_profiles.plot({})


# ----------------------------------------------------------------------------- Fig. 5
def test_fig5_three_fractions_and_s_d(tmp_path):
    z = np.linspace(0, 20, 41)
    total = np.where(z < 15, 0.58, 0.1)
    small = total * (1 - z / 20)
    fig = fig5_volume_fractions.plot(z, small, total - small, total, s_d=14.0, base=0.5,
                                     surface=16.0, out_dir=tmp_path)
    _assert_written(tmp_path, "fig5_volume_fractions")
    (ax,) = fig.axes
    lines = ax.get_lines()
    assert len(lines) == 6  # three fractions, s_d, b, s_f
    for line, values in zip(lines[:3], (small, total - small, total)):
        np.testing.assert_allclose(line.get_xdata(), values)
        np.testing.assert_allclose(line.get_ydata(), z)
    assert lines[3].get_linestyle() == ":" and np.allclose(lines[3].get_ydata(), 14.0)
    assert ax.get_ylim() == (0.0, 20.0)
    assert "1.6" in ax.get_title()


def test_fig5_bad_input():
    z = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="s_d"):
        fig5_volume_fractions.plot(z, z * 0.5, z * 0.5, z, s_d=3.0)
    with pytest.raises(ValueError, match="small"):
        fig5_volume_fractions.plot(z, z * 2, z * 0.5, z, s_d=0.5)
    with pytest.raises(ValueError, match="same length"):
        fig5_volume_fractions.plot(z, z[:3] * 0.5, z * 0.5, z, s_d=0.5)


# ----------------------------------------------------------------------------- Fig. 6
def test_fig6_both_scalings_fit_and_paper(tmp_path):
    ratio = np.array([1.1, 1.5, 2.0])
    peclet = saturation(ratio, 7.35, 5.21)
    results = {"size_ratio": ratio, "peclet": peclet, "peclet_ci_low": peclet - 0.4,
               "peclet_ci_high": peclet + 0.6, "peclet_dense": peclet - 1.0,
               "peclet_dense_ci_low": peclet - 1.5, "peclet_dense_ci_high": peclet - 0.5}
    fig = fig6_peclet.plot(results, fit={"P_max": 7.0, "k": 5.0}, out_dir=tmp_path)
    _assert_written(tmp_path, "fig6_peclet")
    (ax,) = fig.axes
    full, dense = ax.containers
    np.testing.assert_allclose(full.lines[0].get_xdata(), ratio)
    np.testing.assert_allclose(full.lines[0].get_ydata(), peclet)
    np.testing.assert_allclose(dense.lines[0].get_ydata(), peclet - 1.0)
    segments = full.lines[2][0].get_segments()  # error bar extents = CI
    np.testing.assert_allclose([s[:, 1] for s in segments], np.c_[peclet - 0.4, peclet + 0.6])
    curves = [line for line in ax.get_lines() if line.get_label().startswith(("eq. (13)", "paper"))]
    assert len(curves) == 2
    x = curves[0].get_xdata()
    np.testing.assert_allclose(curves[0].get_ydata(), 7.0 * (1 - np.exp(-5.0 * (x - 1))))
    np.testing.assert_allclose(curves[1].get_ydata(), 7.35 * (1 - np.exp(-5.21 * (x - 1))))
    assert ax.get_xlim()[0] == 1.0 and ax.get_xlim()[1] >= 2.0
    assert ax.get_ylim()[0] == 0.0


def test_fig6_without_optional_columns():
    fig = fig6_peclet.plot({"size_ratio": [1.2], "peclet": [4.0]}, paper=None)
    (ax,) = fig.axes
    assert len(ax.containers) == 1 and ax.containers[0].has_yerr is False
    assert len(ax.get_lines()) == 1  # the marker only


def test_fig6_bad_input():
    with pytest.raises(ValueError, match="size_ratio"):
        fig6_peclet.plot({"size_ratio": [0.5], "peclet": [1.0]})
    with pytest.raises(ValueError, match="ci_low"):
        fig6_peclet.plot({"size_ratio": [1.5], "peclet": [1.0], "peclet_ci_low": [2.0],
                          "peclet_ci_high": [3.0]})
    with pytest.raises(ValueError, match="peclet"):
        fig6_peclet.plot({"size_ratio": [1.5]})


def test_sweep_plot_one_series_per_other_field_value(tmp_path):
    rows = [{"particles.size_ratio": r, "contact.mu": mu, "peclet": p, "peclet_ci_low": p - 1,
             "peclet_ci_high": p + 0.5, "status": st}
            for r, mu, p, st in [(2.0, 0.3, 9.5, "not steady, fitted"), (1.5, 0.3, 7.0, "ok"),
                                 (1.5, 0.5, 6.0, "ok"), (2.0, 0.5, float("nan"), "not steady")]]
    fig = sweep_peclet.plot(rows, ["particles.size_ratio", "contact.mu"], out_dir=tmp_path)
    assert (tmp_path / "sweep_peclet.png").exists() and (tmp_path / "sweep_peclet.pdf").exists()
    (ax,) = fig.axes
    assert ax.get_xlabel() == "particles.size_ratio"
    assert [c.get_label() for c in ax.containers] == ["mu = 0.3", "mu = 0.5 (1 without P_s)"]
    line = ax.containers[0].lines[0]
    assert list(line.get_xdata()) == [1.5, 2.0] and list(line.get_ydata()) == [7.0, 9.5]   # sorted by x
    seg = ax.containers[0].lines[2][0].get_segments()
    assert [tuple(s[:, 1]) for s in seg] == [(6.0, 7.5), (8.5, 10.0)]                     # the intervals
    hollow = [ln for ln in ax.lines if ln.get_markerfacecolor() == "white" and len(ln.get_xdata())]
    assert len(hollow) == 1 and list(hollow[0].get_xdata()) == [2.0]                        # not steady
    plt.close(fig)
    rows[3]["status"] = "arrested"   # a flow that stopped: a cross on the axis, not "without P_s"
    fig = sweep_peclet.plot(rows, ["particles.size_ratio", "contact.mu"])
    (ax,) = fig.axes
    assert [c.get_label() for c in ax.containers] == ["mu = 0.3", "mu = 0.5"]
    crosses = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert len(crosses) == 1 and list(crosses[0].get_xdata()) == [2.0] and list(crosses[0].get_ydata()) == [0.0]
    assert "x: flow arrested" in ax.get_title()
    plt.close(fig)


def test_sweep_plot_categories_and_a_field_that_does_not_vary():
    rows = [{"contact.model": m, "seed": 3, "peclet": p} for m, p in [("normal", 2.0), ("friction", 9.0)]]
    fig = sweep_peclet.plot(rows, ["seed", "contact.model"])   # x: the first field that varies
    (ax,) = fig.axes
    assert ax.get_xlabel() == "contact.model"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["normal", "friction"]
    assert [c.get_label() for c in ax.containers] == ["seed = 3"]
    plt.close(fig)
    with pytest.raises(ValueError, match="'contact.mu' is not a column"):
        sweep_peclet.plot(rows, ["contact.mu"])
    with pytest.raises(ValueError, match="rows: must not be empty"):
        sweep_peclet.plot([], ["contact.mu"])


def test_sweep_plot_draws_each_series_eq13_fit():
    rows = [{"particles.size_ratio": r, "contact.mu": mu, "peclet": float(saturation(r, p, 5.0))}
            for mu, p in ((0.3, 6.0), (0.5, 8.0)) for r in (1.2, 1.5, 2.0)]
    fits = [{"series": {"contact.mu": 0.3}, "P_max": 6.0, "k": 5.0},
            {"series": {"contact.mu": 0.5}, "note": "not fitted"}]
    fig = sweep_peclet.plot(rows, ["particles.size_ratio", "contact.mu"], fits=fits)
    (ax,) = fig.axes
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(dashed) == 1 and dashed[0].get_label().startswith("eq. (13): P_max 6")
    x, y = dashed[0].get_data()
    assert np.allclose(y, saturation(x, 6.0, 5.0)) and x[0] == 1.0
    plt.close(fig)


def test_sweep_plot_a_run_length_zipped_with_the_ratio_is_one_series():
    """Each ratio its own t_end (a zip, as the presets run): one curve with its eq. (13) fit,
    not one point per run length; a grid over run lengths keeps a curve per length."""
    zipped = [{"particles.size_ratio": r, "time.t_end": t, "peclet": float(saturation(r, 7.0, 5.0))}
              for r, t in ((1.2, 3000.0), (1.5, 2000.0), (2.0, 1500.0))]
    fits = [{"series": {}, "P_max": 7.0, "k": 5.0}]
    fig = sweep_peclet.plot(zipped, ["particles.size_ratio", "time.t_end"], fits=fits)
    (ax,) = fig.axes
    assert [c.get_label() for c in ax.containers] == ["P_s"]
    assert len([ln for ln in ax.lines if ln.get_linestyle() == "--"]) == 1
    plt.close(fig)
    grid = [{**row, "time.t_end": t} for row in zipped for t in (1000.0, 2000.0)]
    fig = sweep_peclet.plot(grid, ["particles.size_ratio", "time.t_end"])
    assert [c.get_label() for c in fig.axes[0].containers] == ["t_end = 1000.0", "t_end = 2000.0"]
    plt.close(fig)

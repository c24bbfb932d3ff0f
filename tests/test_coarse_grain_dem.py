"""End to end on a small DEM run: profiles(run_dir), lithostatic stress in flow, the CLI."""

import json

import numpy as np
import pytest
from scipy.integrate import trapezoid

import dem
from compare.bounds import flow_bounds
from compare.cli import main
from dem.profiles import time_average

T_END = 30.0


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 10 x 5 d_s chute, ratio 1.5, 300 small particles, the as-run law, 25 degrees."""
    path = tmp_path_factory.mktemp("tinyflow") / "run"
    scene = dem.Scene.tiny(1.5, 300, t_end=T_END).replace(
        seed=1, time={"dt_over_tc": 0.02, "t_end": T_END, "output_interval": 0.2,
                      "checkpoint_interval": T_END})
    dem.simulate(scene, path, progress=False, threads=1)
    return path


def test_steady_flow_stress_is_lithostatic(run_dir):
    prof = dem.profiles(run_dir)
    assert (run_dir / "profiles.nc").exists()
    assert prof.attrs["stress_source"] == "kinetic+contact"
    assert prof.attrs["size_ratio"] == pytest.approx(1.5)
    avg = time_average(prof, 12.0, T_END)
    z, rho = avg.z.values, avg.density.values
    weight = np.cos(np.radians(25.0)) * np.array([trapezoid(rho[k:], z[k:]) for k in range(z.size)])
    bd = flow_bounds(avg)
    sig = avg.stress_zz.values
    inside = (sig > 0.2 * sig.max()) & (z > float(bd.b) + 0.5)
    assert inside.sum() > 30
    # the bulk to 2% on average and to 2.5% where the stress is above half its maximum; the thin
    # top is noisier (its largest deviation was 1.3-3.9% over seeds 1-3 at t = 12..30)
    rel = np.abs(sig / weight - 1)
    assert rel[inside].mean() < 0.02
    assert rel[inside & (sig > 0.5 * sig.max())].max() < 0.025
    assert float(avg.velocity_x.max()) > 0.5  # it flows
    # in steady flow the shear stress carries the down-slope weight: -sxz / szz = tan(theta);
    # this short run still accelerates a little, so the ratio falls short: 0.92-1.02 tan(theta)
    # over seeds 1-12 with two engine versions (24 runs, median 0.98)
    ratio = -avg.stress_xz.values[inside] / sig[inside]
    assert np.median(ratio) == pytest.approx(np.tan(np.radians(25.0)), rel=0.1)
    # the coarse-grained volume integrates to the flowing particles' volume
    snap = dem.read_snapshots(run_dir)[-1]
    vol = np.pi / 6 * np.sum(snap.diameters[~snap.fixed] ** 3)
    area = snap.box_length * snap.box_width
    assert trapezoid(prof.volume.isel(t=-1), z) * area == pytest.approx(vol, rel=1e-6)


def test_saved_profiles_are_compressed_and_lossless(run_dir):
    """profiles.nc is gzip-compressed (zero above the surface) and reads back bit for bit."""
    import h5py
    import xarray as xr

    fresh = dem.profiles(run_dir, recompute=True)
    with xr.open_dataset(run_dir / "profiles.nc", engine="h5netcdf") as saved:
        xr.testing.assert_identical(saved.load(), fresh)
    with h5py.File(run_dir / "profiles.nc", "r") as f:
        assert f["phi"].compression == "gzip"
        stored = sum(f[k].id.get_storage_size() for k in f if f[k].ndim == 2)
        raw = sum(f[k].size * f[k].dtype.itemsize for k in f if f[k].ndim == 2)
    assert stored < 0.7 * raw


def test_cli_profiles_and_fit(run_dir, capsys):
    assert main(["profiles", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "free surface s_f" in out
    assert (run_dir / "figures" / "fig3_com.png").exists()
    assert (run_dir / "figures" / "fig5_volume_fractions.png").exists()
    assert main(["fit", str(run_dir), "--window", "12", str(T_END)]) == 0
    out = capsys.readouterr().out
    assert "zhat_f (full depth): P_s =" in out and "95% [" in out
    assert "two halves fitted apart: z = " in out
    rec = json.loads((run_dir / "fit.json").read_text())
    assert rec["f"]["ci95"][0] <= rec["f"]["peclet"] <= rec["f"]["ci95"][1]
    assert "halves_z" in rec
    assert (run_dir / "figures" / "fig4_profiles.png").exists()


def test_cli_fit_takes_the_steady_tolerance_in_peclet_terms(run_dir, capsys):
    """``segcal fit --peclet-tolerance F``: the steady test's tolerance is then F of P_s (eq. 7,
    compare.steady.peclet_tolerance), named in its verdict; a value outside (0, 1) is refused."""
    from compare.steady import steady_keywords

    prof = dem.profiles(run_dir)
    tol = steady_keywords(prof, {"peclet_tolerance": 0.2})["tolerance"]
    assert main(["fit", str(run_dir), "--force", "--peclet-tolerance", "0.2"]) == 0
    assert f"{tol:.3g}" in capsys.readouterr().out
    assert main(["fit", str(run_dir), "--force", "--peclet-tolerance", "2"]) == 2
    assert "peclet_tolerance = 2" in capsys.readouterr().err


def test_saved_profiles_are_reused_without_reading_the_snapshots(run_dir, monkeypatch):
    import dem.snapshots
    import xarray as xr

    first = dem.profiles(run_dir)

    def refuse(path):
        raise AssertionError(f"read {path}")

    monkeypatch.setattr(dem.snapshots, "read_snapshot", refuse)
    again = dem.profiles(run_dir)
    xr.testing.assert_identical(again, first)
    with pytest.raises(AssertionError, match="read"):   # a fresh computation does read them
        dem.profiles(run_dir, recompute=True, save=False)

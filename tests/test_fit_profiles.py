"""fit_profiles on a synthetic (t, z) profile set with a known P_s, b and s; refusal when not steady."""

import numpy as np
import pytest
import xarray as xr
from scipy.special import expit

from compare.fit import fit_profiles
from compare.steady import NotSteadyError
from continuum import steady_profile


def synthetic_run(peclet=7.35, b=1.0, s=21.0, drift=0.0, seed=0):
    rng = np.random.default_rng(seed)
    z = np.arange(-2.0, 26.0, 0.1)
    t = np.arange(0.0, 1000.0, 5.0)
    zhat = np.clip((z - b) / (s - b), 0, 1)
    vol = 0.58 * (expit((z - b + 0.5) / 0.2) - expit((z - s - 0.5) / 0.2)) + 1e-3
    phi_true = steady_profile(zhat, 0.5, peclet)
    phi = np.clip(phi_true[None, :] + 0.01 * rng.normal(size=(t.size, z.size)), 0, 1)
    stress = 30.0 * np.clip((s - z) / (s - b), 0, 1)
    ds = xr.Dataset(
        {
            "volume": (("t", "z"), np.broadcast_to(vol, (t.size, z.size)).copy()),
            "volume_small": (("t", "z"), phi * vol),
            "volume_large": (("t", "z"), (1 - phi) * vol),
            "density": (("t", "z"), np.broadcast_to(vol * 6 / np.pi, (t.size, z.size)).copy()),
            "stress_zz": (("t", "z"), np.broadcast_to(stress, (t.size, z.size)).copy()),
            "com_small": ("t", 8.0 + 0.05 * rng.normal(size=t.size) - drift * t),
            "com_large": ("t", 14.0 + 0.05 * rng.normal(size=t.size) + drift * t),
        },
        coords={"t": t, "z": z}, attrs={"width": 0.5, "size_ratio": 2.0},
    )
    ds["phi"] = ds.volume_small / ds.volume
    return ds


def test_fit_profiles_recovers_peclet_and_bounds():
    res = fit_profiles(synthetic_run())
    assert res["steady"].steady
    assert float(res["bounds"].b) == pytest.approx(1.0, abs=1e-6)
    assert float(res["bounds"].s_f) == pytest.approx(21.0, abs=1e-6)
    f = res["f"]
    assert f.method == "blocks" and f.block_peclets.size == 5
    assert f.ci95[0] <= 7.35 <= f.ci95[1]
    assert f.peclet == pytest.approx(7.35, rel=0.02)
    assert f.phi0 == pytest.approx(0.5, abs=0.01)
    assert res["f_hac"].method == "hac"
    assert res["d"] is not None and res["d"].scaling == "d"


def test_a_drifting_run_is_refused_not_fitted():
    ds = synthetic_run(drift=0.002)
    with pytest.raises(NotSteadyError, match="not steady"):
        fit_profiles(ds)
    res = fit_profiles(ds, require_steady=False)  # asked for explicitly: the last quarter
    assert not res["steady"].steady and res["window"][0] >= 0.74 * 995
    res = fit_profiles(ds, window=(500, 995))
    assert res["steady"] is None and res["window"] == (500.0, 995.0)


def test_steady_kwargs_take_the_tolerance_in_peclet_terms():
    """``steady_kwargs={"peclet_tolerance": 0.1}`` (as a preset's ``steady``): the drift
    tolerance is the centre-of-mass shift of 10 % in P_s by eq. (7) over this run's depth and
    gap (compare.steady.peclet_tolerance), not 10 % of the gap; a creep that the default
    passes is then refused."""
    from compare.steady import peclet_tolerance

    still = fit_profiles(synthetic_run(), steady_kwargs={"peclet_tolerance": 0.1})["steady"]
    assert still.steady and still.tolerance == pytest.approx(peclet_tolerance(6.0, 20.0)[0], rel=0.02)
    assert fit_profiles(synthetic_run())["steady"].tolerance == pytest.approx(0.6, rel=0.02)
    creep = synthetic_run(drift=0.0004)
    assert fit_profiles(creep)["steady"].steady
    with pytest.raises(NotSteadyError):
        fit_profiles(creep, steady_kwargs={"peclet_tolerance": 0.1})
    with pytest.raises(ValueError, match="peclet_tolerance = 10"):
        fit_profiles(creep, steady_kwargs={"peclet_tolerance": 10})

"""Stability at the extremes (issue 7, item 3; docs/extremes.md): each case runs, fits, or is
refused with a message naming the field, the value and the allowed range."""

import os
from unittest import mock

import numpy as np
import pytest

import dem
from compare.fit import fit_peclet, fit_profiles
from compare.steady import steady_state
from continuum import steady_profile


# ----------------------------------------------------------------------------- time step
@pytest.fixture(scope="module")
def flowing(tmp_path_factory):
    """A tiny chute (ratio 1.5, 120 small + 36 large) flowing after t = 3 at dt = t_c / 50."""
    scene = dem.Scene.tiny(n_small=120, t_end=3.0)
    sim = dem.Simulation(scene, threads=1)
    sim.step(int(round(3.0 / sim.dt)))
    path = tmp_path_factory.mktemp("flowing") / "checkpoint.h5"
    sim.save_checkpoint(path)
    return scene, path


def _run_at(flowing, dt_over_tc, t):
    scene, path = flowing
    sim = dem.Simulation.from_checkpoint(path, scene=scene.replace(time={"dt_over_tc": dt_over_tc}),
                                         threads=1)
    sim.step(int(round(t / sim.dt)))
    return sim


@pytest.mark.parametrize("dt_over_tc", [0.3, 0.5, 1.0])
def test_a_too_large_dt_raises_the_named_error_not_nan(flowing, dt_over_tc):
    with pytest.raises(dem.TimeStepTooLarge, match=r"time\.dt_over_tc <= 0\.02"):
        _run_at(flowing, dt_over_tc, 5.0)


def test_below_the_threshold_the_flow_stays_finite(flowing):
    sim = _run_at(flowing, 0.1, 2.0)
    n = sim.n_flow
    assert np.all(np.isfinite(sim.positions)) and np.all(np.isfinite(sim.velocities))
    assert sim.velocities[:n, 0].mean() > 0.3


def test_dt_over_tc_outside_its_range_is_refused_naming_it():
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"time\.dt_over_tc = .*must be finite and in \(0\.0, 1\.0\]"):
            dem.Scene.tiny().replace(time={"dt_over_tc": bad})


# ----------------------------------------------------------------------------- size ratio 1
def test_size_ratio_one_runs_with_two_identical_species_labelled_small_and_large():
    scene = dem.Scene.tiny(size_ratio=1.0, n_small=60, t_end=0.2).replace(
        time={"output_interval": 0.1, "checkpoint_interval": 0.2})
    assert scene.particles.n_large == 60
    sim = dem.Simulation(scene, threads=1)
    flow = sim.species != 2
    assert np.all(sim.diameters[flow] == 1.0)
    assert (sim.species == 0).sum() == 60 and (sim.species == 1).sum() == 60
    sim.step(200)
    snap = sim.snapshot()
    assert snap.small.sum() == 60 and snap.large.sum() == 60
    assert np.all(np.isfinite(snap.positions))
    ds = dem.profiles_from_snapshots([snap])
    assert ds.attrs["size_ratio"] == 1.0


def _no_segregation_run(seed):
    """Profiles of a flow with no segregation (phi = 0.5 + noise) and centres of mass that
    coincide up to noise, as at size ratio 1."""
    from test_fit_profiles import synthetic_run

    ds = synthetic_run(peclet=0.0, seed=seed)
    rng = np.random.default_rng(seed + 10)
    ds["com_large"] = ds.com_small + 0.05 * rng.normal(size=ds.t.size)
    return ds


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_no_segregation_is_steady_and_its_interval_holds_zero(seed):
    ds = _no_segregation_run(seed)
    st = steady_state(ds.t.values, ds)
    assert st.steady and st.tolerance == pytest.approx(0.1)  # the floor, not 10 % of a ~0 gap
    res = fit_profiles(ds)
    for key in ("f", "d"):
        assert res[key].ci95[0] == 0.0 and res[key].peclet < 0.05
    # without the floor no such run could be steady
    assert not steady_state(ds.t.values, ds, min_tolerance=0.0).steady


# ----------------------------------------------------------------------------- size ratio 3
def test_size_ratio_three_needs_a_wider_box_and_says_so():
    with pytest.raises(ValueError, match=r"box\.width = 5\.0: must be >= 6\.2"):
        dem.Scene.tiny(size_ratio=3.0)
    # (at the tiny scene's solid fraction 0.3 a late large particle finds no room and the
    # insertion starts again, large first: 6 s; the quick preset's 0.2 takes 0.15 s)
    scene = dem.Scene.tiny(size_ratio=3.0, n_small=100, box={"length": 10.0, "width": 7.0},
                           start={"solid_fraction": 0.2})
    assert scene.particles.n_large == 4
    sim = dem.Simulation(scene, threads=1)
    sim.step(300)
    assert np.all(np.isfinite(sim.positions))


# ----------------------------------------------------------------------------- contact law
@pytest.mark.parametrize("contact", [{"mu": 0.0}, {"r_c": 0.99}, {"r_c": 1.0},
                                     {"mu": 0.0, "model": "tangential-dissipation"}])
def test_frictionless_and_elastic_contacts_run(contact):
    scene = dem.Scene.tiny(n_small=80).replace(contact=contact)
    sim = dem.Simulation(scene, threads=1)
    sim.step(int(round(1.0 / sim.dt)))
    assert np.all(np.isfinite(sim.positions)) and np.all(np.isfinite(sim.angular_velocities))
    if contact.get("r_c") == 1.0:
        assert scene.contact.gamma_n == 0.0


@pytest.mark.parametrize("contact, match", [
    ({"r_c": 0.0}, r"contact\.r_c = 0\.0: must be finite and in \(0\.0, 1\.0\]"),
    ({"r_c": 1.01}, r"contact\.r_c = 1\.01: must be finite and in \(0\.0, 1\.0\]"),
    ({"mu": -0.1}, r"contact\.mu = -0\.1: must be finite and in \[0\.0, 100\.0\]"),
])
def test_contact_values_outside_their_range_are_refused_naming_field_value_range(contact, match):
    with pytest.raises(ValueError, match=match):
        dem.Scene.tiny().replace(contact=contact)


# ----------------------------------------------------------------------------- phi0
@pytest.mark.parametrize("phi0", [0.1, 0.9])
def test_phi0_extremes_build(phi0):
    scene = dem.Scene.tiny(size_ratio=2.0, n_small=200).replace(particles={"phi0": phi0})
    p = scene.particles
    vol_s, vol_l = p.n_small, p.n_large * 8.0
    assert vol_s / (vol_s + vol_l) == pytest.approx(phi0, abs=0.02)


@pytest.mark.parametrize("phi0", [0.1, 0.9])
@pytest.mark.parametrize("peclet", [2.0, 7.35])
def test_phi0_extremes_fit(phi0, peclet):
    """Eq. (7) with phi0 = 0.1 or 0.9, five noisy blocks (noise 0.04 sqrt(phi (1 - phi)):
    it vanishes where one species is pure, as in a coarse-grained profile)."""
    z = np.linspace(0.0, 1.0, 150)
    rng = np.random.default_rng(0)
    truth = steady_profile(z, phi0, peclet)
    blocks = truth[None, :] + 0.04 * np.sqrt(truth * (1 - truth)) * rng.normal(size=(5, z.size))
    fit = fit_peclet(z, blocks)
    assert fit.phi0 == pytest.approx(phi0, abs=0.01)
    assert fit.ci95[0] <= peclet <= fit.ci95[1]
    assert fit.peclet == pytest.approx(peclet, rel=0.05)


# ----------------------------------------------------------------------------- the driver's scenes
def test_extremes_driver_runs_the_documented_scene(load_benchmark):
    """benchmarks/extremes.py's scenes are the one docs/extremes.md was measured on (the quick
    preset of 2026-12-12 before issue 7: the as-run law, dt = t_c/25, 10 x 5 d_s, 270 small,
    t = 400), written out, not taken from a preset that has changed since."""
    # the script sets NUMBA_NUM_THREADS for itself: leaked, it breaks later tests' Numba compiles
    with mock.patch.dict(os.environ):
        ex = load_benchmark("extremes")
    law = dem.Scene.paper_as_run(2.0).contact
    for name in ex.SCENES:
        s = ex._scene(name)
        assert s.contact.t_c == law.t_c and s.contact.model == "friction"
        assert s.time.dt_over_tc == 0.04 and s.time.t_end in (100.0, 400.0) and s.start.kind == "mixed"
    base = ex._scene("ratio1")
    assert (base.contact.r_c, base.contact.mu) == (law.r_c, 0.8)
    assert (base.particles.n_small, base.box.length, base.box.width, base.time.output_interval) == (270, 10.0, 5.0, 4.0)
    assert ex._scene_dt_base().particles.size_ratio == 1.5 and ex._scene_dt_base().contact == law
    an = ex.extremes_analysis()     # the fits' analysis, written out too
    assert (an.width, an.dz, an.kappa, an.n_blocks, an.steady) == (0.5, 0.1, 0.01, 5, {"n_blocks": 8, "min_tail": 0.25})
    assert an.window is None and an.base == ex.extremes_base()

"""The well-mixed, steadily flowing start (dem.prepare): segregation suppressed, then released."""

import numpy as np
import pytest

from dem import Scene, build
from dem.prepare import overlap_values, overlaps, prepare_mixed, suppress_displacement, suppress_segregation
from dem.snapshots import SPECIES_SMALL


def test_suppression_removes_the_species_drift_and_keeps_layer_momentum():
    rng = np.random.default_rng(0)
    n = 2000
    z = rng.uniform(0, 10, n)
    small = rng.uniform(size=n) < 0.6
    mass = np.where(small, 1.0, 8.0)
    w = rng.normal(0, 0.3, n) + np.where(small, -0.05, 0.04)  # small particles sink
    out = suppress_segregation(z, w, mass, small, 1.0)
    k = np.floor(z - z.min()).astype(int)
    for layer in range(10):
        m = k == layer
        assert np.sum(mass[m] * out[m]) == pytest.approx(np.sum(mass[m] * w[m]), abs=1e-9)
        ws = np.average(out[m & small], weights=mass[m & small])
        wl = np.average(out[m & ~small], weights=mass[m & ~small])
        assert ws == pytest.approx(wl, abs=1e-12)
    # fluctuations about the means are untouched
    assert np.std(out[small] - w[small]) < 0.05


def test_displacement_correction_removes_the_species_relative_displacement():
    rng = np.random.default_rng(1)
    n = 2000
    z_prev = rng.uniform(0, 10, n)
    small = rng.uniform(size=n) < 0.6
    mass = np.where(small, 1.0, 8.0)
    z = z_prev + rng.normal(0, 1e-3, n) + np.where(small, -2e-4, 1e-4)  # small ones sank
    out = suppress_displacement(z, z_prev, mass, small, 1.0)
    k = np.floor(z_prev - z_prev.min()).astype(int)
    for layer in range(10):
        m = k == layer
        # the layer's centre of mass is where the flow put it
        assert np.sum(mass[m] * out[m]) == pytest.approx(np.sum(mass[m] * z[m]), abs=1e-9)
        ds = np.average((out - z_prev)[m & small], weights=mass[m & small])
        dl = np.average((out - z_prev)[m & ~small], weights=mass[m & ~small])
        assert ds == pytest.approx(dl, abs=1e-12)
    assert np.max(np.abs(out - z)) < 1e-3  # shifts of the order of the drift, not of d_s


AS_RUN_TC = Scene.tiny().contact.t_c  # 0.0287: the authors' driver's law
CAPTION_TC = 0.005  # the paper's Table 1 caption


def tiny_settled(t_c):
    """The tiny chute (ratio 1.5, 130 particles, about 3 d_s deep) from a dense mixed slab,
    dt = t_c / 25 as the quick preset, prepared for 8 sqrt(d_s/g): settled and flowing."""
    scene = Scene.tiny(size_ratio=1.5, n_small=100, time={"dt_over_tc": 0.04},
                       start={"kind": "mixed", "solid_fraction": 0.45}, contact={"t_c": t_c})
    return scene, prepare_mixed(scene, max_time=8.0, window=1.0)


@pytest.fixture(scope="module")
def prepared():
    return tiny_settled(AS_RUN_TC)


@pytest.fixture(scope="module")
def prepared_stiff():
    return tiny_settled(CAPTION_TC)


def test_the_mixed_packing_is_overlap_free():
    scene = Scene.tiny(size_ratio=1.5, n_small=100)
    p = build(scene)

    class Snap:  # what overlaps() reads
        positions, diameters = p.positions, p.diameters
        fixed = p.fixed
        box_length, box_width = scene.box.length, scene.box.width

    worst, n_over = overlaps(Snap, scene.base.wall_z)
    assert worst <= 0.0 and n_over == 0


def released_gap(prep):
    """Centre-of-mass gap (large - small) at the release and its standard error under
    random labels [d_s]."""
    snap = prep.simulation.snapshot()
    nf = prep.simulation.n_flow
    z = snap.positions[:nf, 2]
    small = snap.species[:nf] == SPECIES_SMALL
    m = snap.diameters[:nf] ** 3
    gap = np.average(z[~small], weights=m[~small]) - np.average(z[small], weights=m[small])
    se = np.std(z) * np.sqrt(1 / small.sum() + 1 / (~small).sum())
    return gap, se


@pytest.mark.parametrize("which", ["prepared", "prepared_stiff"])
def test_released_state_is_well_mixed(which, request):
    scene, prep = request.getfixturevalue(which)
    sim = prep.simulation
    assert prep.t_release == pytest.approx(sim.time) and prep.corrections > 0
    gap, se = released_gap(prep)
    assert abs(gap) < 3 * se, f"centre-of-mass gap {gap:.3f} d_s, noise {se:.3f}"
    h = prep.history
    assert len(h["u"]) >= 2 and np.all(np.isfinite(h["u"])) and np.all(h["u"][1:] > 0.1)
    # the position correction's shifts are small (of the order of the drift per correction)
    assert 0 < np.max(h["max_shift"]) < 0.01


def test_no_overlap_above_one_percent_with_the_caption_contact_law(prepared_stiff, prepared):
    """The issue's criterion at t = 0. It holds with the paper's caption law (t_c = 0.005);
    the as-run law's contacts last 5.7 times longer and its flowing overlaps are larger by
    about that factor or more (docs/transient.md: 2.9% of d_s at the release of the 20 d_s deep
    run); here, in a shallow slow flow, it stays below 3%."""
    scene, prep = prepared_stiff
    worst, n_over = overlaps(prep.simulation.snapshot(), scene.base.wall_z)
    assert worst < 0.01 and n_over == 0, f"largest overlap {worst:.4f} d_s, {n_over} above 1%"
    scene_soft, prep_soft = prepared
    worst_soft, n_soft = overlaps(prep_soft.simulation.snapshot(), scene_soft.base.wall_z)
    assert worst_soft < 0.03 and n_soft <= 0.02 * prep_soft.simulation.n_flow
    # overlaps shrink with the contact time (between t_c for collisions and t_c^2 for loads)
    assert worst < worst_soft * (CAPTION_TC / AS_RUN_TC)


def test_bad_input():
    with pytest.raises(ValueError, match="start.kind"):
        prepare_mixed(Scene.tiny().replace(start={"kind": "random"}))
    with pytest.raises(ValueError, match="window"):
        prepare_mixed(Scene.tiny(), max_time=1.0, window=2.0)


def test_particles_touching_the_base_are_left_out_of_the_corrections(prepared):
    """exclude_base: the corrections would push a large particle in a hollow of the base
    into it (docs/transient.md); the mask picks the basal contact layer and nothing above."""
    from dem.prepare import _near_base

    scene, prep = prepared
    sim = prep.simulation
    nf = sim.n_flow
    pos = np.array(sim.positions[:nf])
    near = _near_base(sim, scene)(pos)
    r = 0.5 * sim.diameters[:nf]
    bottom = pos[:, 2] - r
    assert near.any() and not near.all()
    assert np.max(bottom[near]) < np.min(bottom[~near]) + 1.0  # the basal layer only
    assert np.all(near[bottom < scene.base.wall_z + 0.05])
    # no flowing particle sank into the base during the preparation
    assert np.min(pos[:, 2]) > 0.2

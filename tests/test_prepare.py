"""The well-mixed, steadily flowing start (dem.prepare): segregation suppressed, then released."""

import numpy as np
import pytest

from dem import Scene, build
from dem.prepare import overlaps, prepare_mixed, suppress_segregation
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


@pytest.fixture(scope="module")
def prepared():
    scene = Scene.tiny(size_ratio=1.5, n_small=100)
    return scene, prepare_mixed(scene, max_time=1.5, window=0.5)


def test_the_mixed_packing_is_overlap_free():
    scene = Scene.tiny(size_ratio=1.5, n_small=100)
    p = build(scene)

    class Snap:  # what overlaps() reads
        positions, diameters = p.positions, p.diameters
        fixed = p.fixed
        box_length, box_width = scene.box.length, scene.box.width

    worst, n_over = overlaps(Snap, scene.base.wall_z)
    assert worst <= 0.0 and n_over == 0


def test_released_state_is_well_mixed_and_overlaps_small(prepared):
    scene, prep = prepared
    sim = prep.simulation
    assert prep.t_release == pytest.approx(sim.time) and prep.corrections > 0
    snap = sim.snapshot()
    nf = sim.n_flow
    z = snap.positions[:nf, 2]
    small = snap.species[:nf] == SPECIES_SMALL
    m = snap.diameters[:nf] ** 3
    gap = np.average(z[~small], weights=m[~small]) - np.average(z[small], weights=m[small])
    # under random labels the gap of the centres of mass has this standard error
    se = np.std(z) * np.sqrt(1 / small.sum() + 1 / (~small).sum())
    assert abs(gap) < 3 * se, f"centre-of-mass gap {gap:.3f} d_s, noise {se:.3f}"
    # overlaps: those of the soft as-run contact law in a flowing packing, no packing defects
    worst, n_over = overlaps(snap, scene.base.wall_z)
    assert worst < 0.03
    assert n_over <= 0.02 * nf
    assert len(prep.history["u"]) >= 2 and np.all(np.isfinite(prep.history["u"]))


def test_bad_input():
    with pytest.raises(ValueError, match="start.kind"):
        prepare_mixed(Scene.tiny().replace(start={"kind": "random"}))
    with pytest.raises(ValueError, match="window"):
        prepare_mixed(Scene.tiny(), max_time=1.0, window=2.0)

"""Renumbering the flowing particles by height (dem._kernels.renumber, Simulation's
RENUMBER_EVERY): rows move, the physics does not, springs follow their pairs, snapshots and
error messages keep each particle's number, runs resume bit for bit."""

import sys

import numpy as np
import pytest

import dem
from dem import _kernels as K

SIMULATE = sys.modules["dem.simulate"]   # the module (dem.simulate is also the function)


def _springs(engine):
    """{(p, q): delta_t of p relative to q} over listed pairs, by particle number, p < q."""
    i, j, h = engine.pair_history()
    ids = engine.order()
    out = {}
    for a, b, d in zip(ids[i], ids[j], h):
        out[(a, b) if a < b else (b, a)] = d if a < b else -d
    return out


def _landed(model="friction", n_small=200, steps=5000, every=0, threads=1, monkeypatch=None):
    """A tiny chute landed into a dense slab (a few hundred touching pairs)."""
    monkeypatch.setattr(SIMULATE, "RENUMBER_EVERY", every)
    scene = dem.Scene.tiny(n_small=n_small, model=model).replace(start={"solid_fraction": 0.38})
    sim = dem.Simulation(scene, threads=threads)
    sim.step(steps)
    return sim


def test_renumber_permutes_rows_and_flips_the_springs_of_pairs_whose_order_flips(monkeypatch):
    sim = _landed(monkeypatch=monkeypatch)          # never renumbered: the build's numbering
    e = sim.engine
    before = sim.snapshot()
    springs = _springs(e)
    wall_hist = e.wall_hist.copy()
    i, j, h = e.pair_history()
    z = e.pos[:, 2]
    flips = (j < e.n_flow) & (z[i] > z[j]) & np.any(h != 0, axis=1)   # springs the sort turns round
    assert flips.sum() >= 3 and sum(np.any(d != 0) for d in springs.values()) > 10
    moved = K.renumber(e.n_flow, True, e.pos, e.vel, e.omega, e.radius, e.inv_mass, e.inv_inertia, e.acc,
                       e.alpha, e.x_ref, e.disp2, e.wall_hist, e.wall_f, e.wall_t, e.F, e.T, e.ovr, e.ovk,
                       e.ids, e.nl_start, e.nl_j, e.hist, e.scratch_start, e.scratch_j, e.scratch_hist)
    assert moved and np.sum(e.ids != np.arange(e.n_flow)) > 50
    assert np.all(np.diff(e.pos[: e.n_flow, 2]) >= 0)                  # bottom up
    after = sim.snapshot()                                               # particle order: unchanged
    for name in ("positions", "velocities", "angular_velocities", "diameters", "species"):
        assert getattr(after, name).tobytes() == getattr(before, name).tobytes(), name
    assert np.array_equal(e.wall_hist, wall_hist[e.ids])
    assert np.array_equal(e.radius[: e.n_flow], 0.5 * before.diameters[e.ids])
    assert np.array_equal(e.inv_mass[: e.n_flow], 1.0 / before.diameters[e.ids] ** 3)
    i, j, _ = e.pair_history()                                           # rows hold j > i (or a fixed j)
    assert np.all((j > i) | (j >= e.n_flow))
    assert _springs(e).keys() == springs.keys()
    for pair, d in _springs(e).items():
        assert np.array_equal(d, springs[pair]), pair
    # already in order: nothing moves (a retry after a full table renumbers at the same build)
    ids = e.ids.copy()
    assert not K.renumber(e.n_flow, True, e.pos, e.vel, e.omega, e.radius, e.inv_mass, e.inv_inertia, e.acc,
                          e.alpha, e.x_ref, e.disp2, e.wall_hist, e.wall_f, e.wall_t, e.F, e.T, e.ovr, e.ovk,
                          e.ids, e.nl_start, e.nl_j, e.hist, e.scratch_start, e.scratch_j, e.scratch_hist)
    assert np.array_equal(e.ids, ids)


@pytest.mark.parametrize("model,threads", [("friction", 1), ("friction", 2), ("normal", 2)])
def test_renumbering_at_every_build_changes_only_round_off(monkeypatch, model, threads):
    never = _landed(model, every=0, threads=threads, monkeypatch=monkeypatch)
    always = _landed(model, every=1, threads=threads, monkeypatch=monkeypatch)
    assert np.sum(always.engine.ids != np.arange(always.n_flow)) > 50
    assert np.array_equal(never.engine.ids, np.arange(never.n_flow))
    a, b = never.snapshot(), always.snapshot()
    assert np.abs(a.positions - b.positions).max() < 1e-9
    assert np.abs(a.velocities - b.velocities).max() < 1e-9
    assert np.array_equal(a.species, b.species) and np.array_equal(a.diameters, b.diameters)
    if model == "friction":
        sa, sb = _springs(never.engine), _springs(always.engine)
        common = sa.keys() & sb.keys()
        assert len(common) > 0.9 * len(sa)
        assert max(np.abs(sa[k] - sb[k]).max() for k in common) < 1e-9
    # snapshot contacts by particle number: the branch vector is r_i - r_j of those particles
    L = always.scene.box.length
    W = always.scene.box.width
    part = b.contact_j >= 0
    d = b.positions[b.contact_i[part]] - b.positions[b.contact_j[part]]
    d[:, 0] -= L * np.round(d[:, 0] / L)
    d[:, 1] -= W * np.round(d[:, 1] / W)
    assert part.sum() > 50 and np.abs(d - b.contact_branch[part]).max() < 1e-9
    assert np.all(b.contact_i[part] < b.contact_j[part])     # each pair once, i < j by number
    fa = {(i, j): f for i, j, f in zip(a.contact_i, a.contact_j, a.contact_force)}
    fb = {(i, j): f for i, j, f in zip(b.contact_i, b.contact_j, b.contact_force)}
    common = fa.keys() & fb.keys()
    assert len(common) > 0.9 * len(fa)
    assert max(np.abs(fa[k] - fb[k]).max() for k in common) < 1e-6


def test_rows_and_particle_numbers_stay_consistent(monkeypatch, tmp_path):
    sim = _landed(every=1, steps=1500, monkeypatch=monkeypatch)
    e = sim.engine
    ids = sim.ids
    assert np.array_equal(np.sort(ids), np.arange(len(ids)))
    assert np.array_equal(sim.species, sim.parts.species[ids])
    assert np.array_equal(sim.diameters, sim.parts.diameters[ids])
    # a checkpoint restores rows, ids and the per-row constants
    sim.save_checkpoint(tmp_path / "ck.h5")
    back = dem.Simulation.from_checkpoint(tmp_path / "ck.h5")
    assert np.array_equal(back.ids, ids) and np.array_equal(back.species, sim.species)
    for name in ("radius", "inv_mass", "inv_inertia", "pos", "vel", "omega"):
        assert getattr(back.engine, name).tobytes() == getattr(e, name).tobytes(), name
    sim.step(200)
    back.step(200)
    assert back.positions.tobytes() == sim.positions.tobytes()
    # a fault names the particle's number, not its row
    row = int(np.flatnonzero(e.ids != np.arange(e.n_flow))[0])
    sim.velocities[row, 0] = np.nan
    with pytest.raises(dem.NonFiniteState, match=rf"particle {e.ids[row]} has"):
        sim.step(1)


def test_preparation_holds_the_numbering_and_restores_it():
    from dem.prepare import prepare_mixed

    scene = dem.Scene.tiny(n_small=120).replace(start={"kind": "mixed"})
    prep = prepare_mixed(scene, max_time=6.0, window=1.0)
    e = prep.simulation.engine
    assert e.istate[K.I_NBUILDS] >= SIMULATE.RENUMBER_EVERY      # builds enough to have renumbered
    assert np.array_equal(e.ids, np.arange(e.n_flow))             # held: the corrections track rows
    assert e.renumber_every == SIMULATE.RENUMBER_EVERY


def test_renumber_every_is_checked():
    sim = dem.Simulation(dem.Scene.tiny(n_small=60))
    with pytest.raises(ValueError, match="renumber_every"):
        sim.engine.renumber_every = -1

"""The cell + Verlet list finds exactly the pairs an all-pairs search finds, across periodic images."""

import numpy as np
import pytest

import dem


def _all_pairs(pos, radius, n_flow, L, W, extra):
    """(i, j), i flowing, j > i, within r_i + r_j + extra by minimum image: brute force."""
    i, j = np.triu_indices(len(pos), 1)
    keep = i < n_flow
    i, j = i[keep], j[keep]
    d = pos[i] - pos[j]
    d[:, 0] -= L * np.round(d[:, 0] / L)
    d[:, 1] -= W * np.round(d[:, 1] / W)
    close = np.sum(d * d, axis=1) < (radius[i] + radius[j] + extra) ** 2
    return set(zip(i[close].tolist(), j[close].tolist()))


def test_verlet_list_equals_all_pairs_across_periodic_images():
    rng = np.random.default_rng(7)
    L, W = 6.0, 4.5
    pos, d = [], []
    while len(pos) < 120:  # random, some overlapping (by at most 0.2 of the smaller diameter)
        p = np.array([rng.uniform(-L, 2 * L), rng.uniform(-W, 2 * W), rng.uniform(0, 8)])
        di = 1.0 if rng.random() < 0.5 else 1.9
        ok = True
        for q, dq in zip(pos, d):
            x = p - q
            x[0] -= L * np.round(x[0] / L)
            x[1] -= W * np.round(x[1] / W)
            if np.sqrt(x @ x) < 0.5 * (di + dq) - 0.2 * min(di, dq):
                ok = False
                break
        if ok:
            pos.append(p)
            d.append(di)
    pos, d = np.array(pos), np.array(d)
    n = len(d)
    fixed = rng.random(n) < 0.15
    c = dem.Contact(model="friction", r_c=0.6, t_c=0.05)
    skin = 0.3
    _, e = dem.simulate_particles(pos, np.zeros((n, 3)), d, contact=c, t_end=0.0, fixed=fixed,
                                  box=(L, W), skin=skin, max_overlap=0.5, return_engine=True)
    i, j = e.neighbour_pairs()
    found = set(zip(i.tolist(), j.tolist()))
    assert len(found) == len(i)  # no duplicates
    expect = _all_pairs(e.pos, e.radius, e.n_flow, L, W, skin)
    assert found == expect
    # pairs across the periodic boundary are among them
    dx = e.pos[i, 0] - e.pos[j, 0]
    assert np.any(np.abs(dx) > L / 2)
    # and the touching pairs reported as contacts are exactly the overlapping ones
    ci, cj, cf, cb = e.contacts()
    touching = _all_pairs(e.pos, e.radius, e.n_flow, L, W, 0.0)
    assert set(zip(ci.tolist(), cj.tolist())) == touching
    assert np.all(np.linalg.norm(cb, axis=1) < e.radius[ci] + e.radius[cj])


def test_contacts_stay_exact_while_flowing_with_list_rebuilds():
    scene = dem.Scene.tiny(n_small=150, t_end=1.0)
    sim = dem.Simulation(scene)
    e = sim.engine
    L, W = scene.box.length, scene.box.width
    for _ in range(3):
        sim.step(300)
        ci, cj, cf, cb = e.contacts()
        pairs = {(a, b) for a, b in zip(ci.tolist(), cj.tolist()) if b >= 0}
        assert pairs == _all_pairs(e.pos, e.radius, e.n_flow, L, W, 0.0)
    assert e.istate[2] >= 2  # the list was rebuilt along the way


@pytest.mark.parametrize("threads", [1, 2])
def test_shear_frame_rebuilds_less_and_misses_no_contact(threads):
    """The rebuild test measured against the fitted shear profile (_kernels._set_frame) lists
    every touching pair at every step of a fast shear flow over a fixed base, rebuilding
    fewer times than the plain |displacement| < skin / 2 test would; on one thread and on two
    (the threaded step drifts before it rebuilds, so it counts the time since a build another way)."""
    rng = np.random.default_rng(3)
    L, W, H = 8.0, 4.0, 7.0
    base = [(x, y, 0.0) for x in np.arange(0.5, L, 1.0) for y in np.arange(0.5, W, 1.0)]
    pos = []
    while len(pos) < 110:   # overlap-free, small and large, above the base
        p = np.array([rng.uniform(0, L), rng.uniform(0, W), rng.uniform(1.2, H)])
        di = 1.0 if rng.random() < 0.6 else 1.5
        if all(_gap(p, q, L, W) >= 0.5 * (di + dq) for q, dq in pos):
            pos.append((p, di))
    n_flow = len(pos)
    x = np.array([p for p, _ in pos] + base)
    d = np.array([di for _, di in pos] + [1.0] * len(base))
    v = np.zeros_like(x)
    v[:n_flow, 0] = 3.0 * x[:n_flow, 2] + rng.normal(0, 0.3, n_flow)   # shear rate 3 and noise
    v[:n_flow, 1] = 0.5 * x[:n_flow, 2]
    v[:n_flow, 2] = rng.normal(0, 0.3, n_flow)
    fixed = np.arange(len(d)) >= n_flow
    c = dem.Contact(model="friction", r_c=0.6, t_c=0.05)
    _, e = dem.simulate_particles(x, v, d, contact=c, t_end=0.0, fixed=fixed, box=(L, W), skin=0.3,
                                  max_overlap=0.5, return_engine=True, threads=threads)
    frame = e.frame.copy()
    assert abs(frame[2] - 3.0) < 0.3 and abs(frame[3] - 0.5) < 0.3   # the fitted shear (b_x, b_y)
    plain = 0          # rebuilds the plain test would have made on this trajectory
    ref = e.pos[:n_flow].copy()
    for _ in range(400):
        e.step(1)
        moved = e.pos[:n_flow] - ref
        moved[:, 0] -= L * np.round(moved[:, 0] / L)
        moved[:, 1] -= W * np.round(moved[:, 1] / W)
        if np.max(np.sum(moved ** 2, axis=1)) > 0.15 ** 2:
            plain += 1
            ref = e.pos[:n_flow].copy()
        ci, cj, cf, cb = e.contacts()
        listed = {(a, b) for a, b in zip(ci.tolist(), cj.tolist()) if b >= 0}
        assert listed == _all_pairs(e.pos, e.radius, e.n_flow, L, W, 0.0)
    builds = e.istate[2]
    assert 3 <= builds < 0.6 * plain, (builds, plain)


def _gap(p, q, L, W):
    x = p - q
    x[0] -= L * np.round(x[0] / L)
    x[1] -= W * np.round(x[1] / W)
    return np.sqrt(x @ x)


def test_a_row_longer_than_the_row_buffer_is_listed_exactly():
    """A big sphere among many small ones: its row outgrows the list build's row buffer
    (_kernels.ROW_BUF), which is then refilled straight into the table."""
    from dem import _kernels

    L = W = 16.0
    g = np.arange(1.1, 15.5, 1.1)
    lattice = np.stack(np.meshgrid(g, g, np.arange(0.6, 9.0, 1.1), indexing="ij"), -1).reshape(-1, 3)
    big = np.array([8.0, 8.0, 4.0])
    dist = np.linalg.norm(lattice - big, axis=1)
    lattice = lattice[dist > 3.5 + 0.5 - 0.2]   # at most 0.2 d_s into the big sphere
    pos = np.vstack([big, lattice])
    d = np.concatenate([[7.0], np.ones(len(lattice))])
    n = len(d)
    c = dem.Contact(model="friction", r_c=0.6, t_c=0.05)
    skin = 0.3
    _, e = dem.simulate_particles(pos, np.zeros((n, 3)), d, contact=c, t_end=0.0, box=(L, W), skin=skin,
                                  max_overlap=0.5, return_engine=True)
    i, j = e.neighbour_pairs()
    assert np.sum(i == 0) > _kernels.ROW_BUF
    found = set(zip(i.tolist(), j.tolist()))
    assert len(found) == len(i)
    assert found == _all_pairs(e.pos, e.radius, e.n_flow, L, W, skin)


@pytest.mark.parametrize("threads, model", [(1, "friction"), (2, "friction"), (2, "tangential-dissipation")])
def test_the_contact_list_adds_up_to_each_particles_total_force(threads, model):
    """Newton's third law on the reported contacts: for every flowing particle the forces of
    Engine.contacts() (+f where it is i, -f where it is j, the wall's included) add up to the
    total contact force the step integrated (F). The force pass stores the per-pair and wall
    forces only on a call's last step, so they must be that step's."""
    rng = np.random.default_rng(5)
    L, W = 8.4, 5.6   # a 6 x 4 x 3 lattice of spacing 1.4, none touching at the start
    x = np.array([((i % 6 + 0.5) * 1.4, ((i // 6) % 4 + 0.5) * 1.4, 0.7 + 1.4 * (i // 24)) for i in range(72)])
    x[:, :2] += rng.uniform(-0.04, 0.04, (72, 2))
    d = np.where(rng.random(72) < 0.5, 1.0, 1.3)
    v = rng.normal(0, 0.5, (72, 3))
    c = dem.Contact(model=model, r_c=0.6, t_c=0.05)
    _, e = dem.simulate_particles(x, v, d, contact=c, t_end=4.0, box=(L, W), wall_z=0.0, gravity=(0.3, 0, -1),
                                  return_engine=True, threads=threads)
    e.step(37)   # an odd-length call after the run's
    ci, cj, cf, cb = e.contacts()
    assert (cj < 0).sum() >= 5 and (cj >= 0).sum() >= 30   # wall and pair contacts both present
    total = np.zeros((e.n_flow, 3))
    np.add.at(total, ci, cf)
    pair = cj >= 0
    np.add.at(total, cj[pair], -cf[pair])
    scale = np.abs(e.F[:e.n_flow]).max()
    assert np.abs(total - e.F[:e.n_flow]).max() < 1e-12 * scale

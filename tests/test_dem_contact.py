"""Closed-form checks of the contact law (section 2, eqs. 1-2 of the paper)."""

import math

import numba
import numpy as np
import pytest

import dem
from dem import _kernels as K


PAIRS = {"small-small": (1.0, 1.0), "small-large": (1.0, 2.0), "large-large": (2.0, 2.0)}


@pytest.mark.parametrize("model", ["normal", "friction"])
@pytest.mark.parametrize("pair", list(PAIRS))
def test_head_on_collision_restitution_and_contact_time(model, pair):
    """Same k, gamma for every pair: each pair has the closed-form r_c, t_c of its reduced mass."""
    c = dem.Contact(model=model, r_c=0.6, t_c=0.005)
    d = np.array(PAIRS[pair])
    m = d ** 3
    m_red = m[0] * m[1] / (m[0] + m[1])
    e_th, tc_th = dem.restitution_contact_time(c.k_n, c.gamma_n, m_red)
    dt = tc_th / 2000
    gap = 1e-3
    v0 = np.array([1.0, -m[0] / m[1]])  # zero total momentum
    pos = [[0, 0, 0], [0.5 * d.sum() + gap, 0, 0]]
    tr = dem.simulate_particles(pos, [[v0[0], 0, 0], [v0[1], 0, 0]], d, contact=c,
                                t_end=gap / (v0[0] - v0[1]) + 1.3 * tc_th, dt=dt, every=1)
    v = tr.velocities[:, :, 0]
    x = tr.positions[:, :, 0]
    touching = (0.5 * d.sum() - (x[:, 1] - x[:, 0])) > 0
    e = (v[-1, 1] - v[-1, 0]) / (v0[0] - v0[1])
    assert not touching[-1]
    assert abs(e / e_th - 1) < 1e-3
    assert abs(touching.sum() * dt / tc_th - 1) < 1e-3
    # momentum is conserved exactly (to round-off)
    assert abs((m * v[-1]).sum()) < 1e-12


def test_energy_conserved_without_dissipation():
    """r_c = 1, normal forces only, no gravity: many collisions, energy to 1e-4, momentum exact."""
    rng = np.random.default_rng(3)
    c = dem.Contact(model="normal", r_c=1.0, t_c=0.05)
    n_side = 6
    L = 12.0
    g = (np.arange(n_side) + 0.5) * (L / n_side)
    xy = np.array([(a, b) for a in g for b in g])
    n = len(xy)
    d = np.where(rng.random(n) < 0.5, 1.0, 1.4)
    pos = np.column_stack([xy, np.zeros(n)])
    vel = np.column_stack([rng.normal(size=(n, 2)), np.zeros(n)])
    m = d ** 3
    vel[:, :2] -= (m[:, None] * vel[:, :2]).sum(0) / m.sum()
    tr, eng = dem.simulate_particles(pos, vel, d, contact=c, t_end=20.0, dt=c.t_c / 200,
                                     box=(L, L), every=50, return_engine=True)

    def energy(p, v):
        ke = 0.5 * (m[:, None] * v ** 2).sum()
        dx = p[:, None, :] - p[None, :, :]
        dx[..., 0] -= L * np.round(dx[..., 0] / L)
        dx[..., 1] -= L * np.round(dx[..., 1] / L)
        r = np.sqrt((dx ** 2).sum(-1))
        ov = np.clip(0.5 * (d[:, None] + d[None, :]) - r, 0, None)
        np.fill_diagonal(ov, 0)
        return ke + 0.25 * c.k_n * (ov ** 2).sum()

    e0 = energy(tr.positions[0], tr.velocities[0])
    errs = [abs(energy(p, v) / e0 - 1) for p, v in zip(tr.positions, tr.velocities)]
    assert max(errs) < 1e-4
    mom = (m[:, None] * tr.velocities).sum(1)
    assert np.abs(mom).max() < 1e-11
    # it really collided a lot: velocities decorrelated
    assert np.mean(np.abs(tr.velocities[-1] - tr.velocities[0])) > 0.3


def test_sliding_sphere_rolls_at_five_sevenths():
    """A sphere launched sliding without spin on the flat wall: decelerates at mu g, then rolls at 5/7 v0."""
    c = dem.Scene.tiny().contact.__class__(model="friction", r_c=0.4, t_c=0.02, mu=0.3)
    v0 = 2.0
    z0 = 0.5 - 1.0 / c.k_n  # resting overlap under its weight
    tr = dem.simulate_particles([[0, 0, z0]], [[v0, 0, 0]], [1.0], contact=c, t_end=2.0,
                                gravity=(0, 0, -1), wall_z=0.0, every=10)
    vx = tr.velocities[:, 0, 0]
    wy = tr.angular_velocities[:, 0, 1]
    t_slide = 2 * v0 / (7 * c.mu)
    assert abs(vx[-1] / (5 / 7 * v0) - 1) < 5e-3
    assert abs(wy[-1] * 0.5 / vx[-1] - 1) < 5e-3          # rolling: omega r = v
    mid = (tr.t > 0.2 * t_slide) & (tr.t < 0.8 * t_slide)
    slope = np.polyfit(tr.t[mid], vx[mid], 1)[0]
    assert abs(slope / (-c.mu) - 1) < 1e-2


def test_tangential_spring_follows_a_rotating_pair():
    """Eq. (1): as a stuck pair rotates rigidly, delta_t rotates with it and stays in the tangent plane."""
    c = dem.Contact(model="friction", r_c=0.6, t_c=0.01, mu=100.0)
    d = np.array([1.0, 1.0])
    r = 0.99
    omega_pair = 1.0
    dt = 5e-4
    n_steps = int(round(0.5 * math.pi / (omega_pair * dt)))  # a quarter turn
    tr, e = dem.simulate_particles([[0, 0, 0], [r, 0, 0]], [[0, 0, 0], [0, 0, 0]], d, contact=c,
                                   t_end=0.0, dt=dt, return_engine=True)
    delta0 = np.array([0.0, 1e-3, 0.0])
    e.hist[0] = delta0
    centre = e.pos.mean(0).copy()
    numba.set_num_threads(1)
    for s in range(n_steps + 1):
        th = omega_pair * s * dt
        u = np.array([math.cos(th), math.sin(th), 0.0])  # from 0 to 1
        w = np.array([0, 0, omega_pair])
        e.pos[0] = centre - 0.5 * r * u
        e.pos[1] = centre + 0.5 * r * u
        e.vel[0] = np.cross(w, -0.5 * r * u)
        e.vel[1] = np.cross(w, 0.5 * r * u)
        e.omega[:2] = w
        # one chunk: the one-thread pass
        K._set_chunks(e.n_flow, e.nl_start, e.nl_j, e.x_ref, e.pos, e.radius, e.params, e.chunk_start)
        K._forces_rot_chunks(False, True, e.chunk_start, e.pos, e.vel, e.omega, e.radius, e.n_flow, e.params,
                             e.nl_start, e.nl_j, e.hist, e.wall_hist, e.pf, e.F, e.T, e.Fb, e.Tb, e.wall_f,
                             e.wall_t, e.ovr, e.ovk)
    n_end = -np.array([math.cos(th), math.sin(th), 0.0])  # n = (r_0 - r_1)/|.|
    h = e.hist[0]
    expect = np.array([-delta0[1], 0.0, 0.0])             # delta0 turned a quarter about z
    assert abs(np.linalg.norm(h) / np.linalg.norm(delta0) - 1) < 1e-3
    assert np.linalg.norm(h - expect) / np.linalg.norm(delta0) < 2e-3
    assert abs(h @ n_end) / np.linalg.norm(h) < 2e-3


def test_normal_model_has_no_rotation():
    c = dem.Contact(model="normal", r_c=0.6, t_c=0.01)
    tr = dem.simulate_particles([[0, 0, 0.49]], [[1.0, 0, 0]], [1.0], contact=c, t_end=0.5,
                                gravity=(0, 0, -1), wall_z=0.0)
    assert np.all(tr.angular_velocities == 0)
    assert tr.velocities[-1, 0, 0] == 1.0  # no tangential force at all

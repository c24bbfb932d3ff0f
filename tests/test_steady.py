"""Steady-state detection on centre-of-mass series (Fig. 3)."""

import numpy as np
import pytest

from compare.steady import NotSteadyError, steady_state


def ar1(rng, n, sd, tau):
    a = np.exp(-1.0 / tau)
    e = np.zeros(n)
    w = rng.normal(0, 1, n)
    for i in range(1, n):
        e[i] = a * e[i - 1] + np.sqrt(1 - a * a) * w[i]
    return sd * e


def test_exponential_approach_is_steady_after_the_transient():
    rng = np.random.default_rng(0)
    t = np.arange(0, 2000.0, 5.0)
    hits = []
    for _ in range(20):
        small = 5.0 - 3.0 * (1 - np.exp(-t / 150)) + ar1(rng, t.size, 0.1, 3)
        large = 5.0 + 4.0 * (1 - np.exp(-t / 150)) + ar1(rng, t.size, 0.1, 3)
        res = steady_state(t, {"small": small, "large": large})
        assert res.steady
        hits.append(res.t_steady)
    # the transient 4 exp(-t / 150) is below the block noise (~0.03) after t ~ 700
    assert 350 < np.median(hits) < 1100
    assert min(hits) > 250


def test_pure_noise_is_steady_from_the_start():
    rng = np.random.default_rng(1)
    t = np.arange(0, 500.0, 1.0)
    res = steady_state(t, {"small": 3 + ar1(rng, t.size, 0.2, 2)})
    assert res.steady and res.t_steady <= 0.3 * 500
    assert res.window == (res.t_steady, 499.0)


def test_a_drifting_run_is_not_steady_and_is_reported():
    rng = np.random.default_rng(2)
    t = np.arange(0, 500.0, 1.0)
    res = steady_state(t, {"small": 5 - 0.004 * t + rng.normal(0, 0.05, t.size)})
    assert not res.steady and np.isnan(res.t_steady)
    assert "not steady" in res.reason
    with pytest.raises(NotSteadyError, match="run longer"):
        res.require()


def test_tolerance_never_excuses_a_significant_drift():
    t = np.arange(0, 500.0, 1.0)
    y = 5 - 1e-6 * t  # noiseless, tiny drift: significant, so not steady whatever the tolerance
    for tol in (None, 1e-3, np.inf):
        res = steady_state(t, {"s": y}, tolerance=tol)
        assert not res.steady and "'s' fails significant drift" in res.reason
    y = 5 + 0 * t  # exactly still: steady, drift bound 0
    res = steady_state(t, {"s": y}, tolerance=1e-3)
    assert res.steady and res.t_steady == 0 and res.upper["s"] < 1e-12


def _quick_like(rng, gap, creep, sd, tau):
    """COM series of the quick preset's flow (t = 0 .. 400, every 4): small and large centres
    ``gap`` d_s apart, each creeping apart at ``creep`` d_s per unit time, AR(1) noise."""
    t = np.arange(0.0, 400.0, 4.0)
    return t, {"small": 5.0 - gap / 2 - creep * t + ar1(rng, t.size, sd, tau),
               "large": 5.0 + gap / 2 + creep * t + ar1(rng, t.size, sd, tau)}


def test_slow_creep_hidden_by_noise_is_not_steady():
    """Ratio 1.1 in the quick run: COM gap ~1.5 d_s, both centres still creeping (0.6 d_s over
    the run), noise large enough that no drift is significant. The test before this one (no
    tolerance) called 44 of 50 such runs steady; now the drift cannot be shown to be within
    10 % of the gap, so the run is not steady."""
    rng = np.random.default_rng(11)
    accepted = 0
    for _ in range(20):
        t, y = _quick_like(rng, 1.5, 0.0015, 0.15, 8)
        res = steady_state(t, y)
        accepted += res.steady
        if not res.steady:
            assert "not shown to be within the tolerance" in res.reason and "run longer" in res.reason
            assert res.tolerance == pytest.approx(0.1 * 2.1, rel=0.25)  # 10 % of the final gap
    assert accepted <= 1, accepted
    # statistics only (tolerance = inf, the old behaviour) accepts most of them
    rng = np.random.default_rng(11)
    old = sum(steady_state(*_quick_like(rng, 1.5, 0.0015, 0.15, 8), tolerance=np.inf).steady
              for _ in range(20))
    assert old >= 14, old


@pytest.mark.parametrize("tau", [5, 15])
def test_stationary_ar1_is_steady_in_at_least_90_percent(tau):
    """No drift at all, AR(1) noise 0.1 d_s (correlation 5 or 15 outputs), gap 4 d_s: the
    tolerance test must not reject truly steady runs (measured: 2 and 3 of 50 rejected)."""
    rng = np.random.default_rng(100 + tau)
    rejected = sum(not steady_state(*_quick_like(rng, 4.0, 0.0, 0.1, tau)).steady for _ in range(50))
    assert rejected <= 5, rejected


def test_reason_names_the_series_that_failed_and_the_criterion():
    """The old message named the series with the largest drift, which could be one that passed
    (p = 0.2); now it names the failing series, the criterion and its numbers."""
    rng = np.random.default_rng(4)
    t = np.arange(0, 500.0, 1.0)
    noisy = 5 + ar1(rng, t.size, 0.5, 3)     # large random 'drift', not significant
    creeping = 2 + 4e-4 * t + rng.normal(0, 0.01, t.size)  # small, highly significant
    res = steady_state(t, {"noisy": noisy, "creeping": creeping}, tolerance=np.inf)
    assert not res.steady
    assert abs(res.drift["noisy"]) > abs(res.drift["creeping"])  # the old message named 'noisy'
    assert res.p_value["noisy"] > 0.05
    assert "'creeping' fails significant drift (p = " in res.reason
    assert "'noisy'" not in res.reason
    assert "trend +0.0" in res.reason  # its numbers: 4e-4 * 125 = +0.05
    with pytest.raises(NotSteadyError, match="'creeping' fails"):
        res.require()


@pytest.mark.parametrize("kwargs, match", [
    ({"n_blocks": 2}, "n_blocks"), ({"alpha": 0.0}, "alpha"), ({"min_tail": 1.5}, "min_tail"),
    ({"tolerance": 0.0}, "tolerance"), ({"rel_tolerance": -1.0}, "rel_tolerance"),
    ({"series": {"a": np.ones(100), "b": np.ones(100)}, "min_tolerance": 0.0}, "coincide"),
    ({"min_tolerance": -0.1}, "min_tolerance"),
    ({"t": np.arange(5.0)}, "t"), ({"series": {"s": np.ones(99)}}, "series"),
])
def test_bad_input(kwargs, match):
    args = {"t": np.arange(100.0), "series": {"s": np.ones(100)}}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        steady_state(args.pop("t"), args.pop("series"), **args)


# ------------------------------------------------------------------ tolerance in P_s terms
@pytest.mark.parametrize("phi0", [0.3, 0.5, 0.8])
def test_steady_centres_of_mass_against_quadrature_and_limits(phi0):
    """eq. (7)'s centres of mass against adaptive quadrature; the column's total centre of mass
    is 1/2 at every P_s (the solid fraction is uniform); the limits P_s = 0 and large P_s."""
    from scipy.integrate import quad

    from continuum import steady_centres_of_mass, steady_profile

    for p in (0.0, 0.5, 3.0, 7.35, 40.0):
        zs, zl = steady_centres_of_mass(phi0, p)
        f = lambda z: float(steady_profile(z, phi0, p))  # noqa: E731
        assert zs == pytest.approx(quad(lambda z: z * f(z), 0, 1, points=[phi0], limit=200)[0] / phi0, abs=1e-7)
        assert zl == pytest.approx(quad(lambda z: z * (1 - f(z)), 0, 1, points=[phi0], limit=200)[0] / (1 - phi0),
                                   abs=1e-7)
        assert phi0 * zs + (1 - phi0) * zl == pytest.approx(0.5, abs=1e-9)
    assert steady_centres_of_mass(phi0, 0.0) == pytest.approx((0.5, 0.5), abs=1e-12)
    assert steady_centres_of_mass(phi0, 1e4) == pytest.approx((phi0 / 2, (1 + phi0) / 2), abs=1e-3)


@pytest.mark.parametrize("peclet", [1.0, 3.0, 7.35, 12.0])
def test_peclet_tolerance_is_the_com_shift_of_that_change_in_peclet(peclet):
    """The gap of eq. (7) at P_s over a 22 d_s flow gives back P_s, and the tolerance for 10 %
    is the smaller of the two centres of mass' shifts when P_s changes by 10 % (to first
    order: between the actual shifts for +10 % and -10 %)."""
    from continuum import steady_centres_of_mass
    from compare.steady import peclet_tolerance

    depth = 22.0
    zs, zl = steady_centres_of_mass(0.5, peclet)
    tol, p = peclet_tolerance((zl - zs) * depth, depth, rel_peclet=0.1, min_tolerance=0.0)
    assert p == pytest.approx(peclet, rel=1e-4)
    shifts = []
    for f in (1.1, 0.9):
        zs2, zl2 = steady_centres_of_mass(0.5, peclet * f)
        shifts.append(min(abs(zs2 - zs), abs(zl2 - zl)) * depth)
    assert min(shifts) <= tol <= max(shifts) and max(shifts) < 1.35 * min(shifts)
    # saturation: the tolerance in d_s falls as P_s grows past ~5 (eq. 7 saturates)
    assert peclet_tolerance((zl - zs) * depth, depth)[0] < 0.5 * 0.1 * (zl - zs) * depth or peclet < 2


def test_peclet_tolerance_floor_and_bad_input():
    from compare.steady import peclet_tolerance

    assert peclet_tolerance(0.0, 10.0) == (0.1, 0.0)          # no gap: the floor
    assert peclet_tolerance(-0.3, 10.0, min_tolerance=0.05)[0] == 0.05
    tol, p = peclet_tolerance(6.0, 10.0)                       # beyond full segregation
    assert p == 200.0 and tol == 0.1
    for kwargs, match in (({"depth": 0.0}, "depth"), ({"depth": float("nan")}, "depth"),
                          ({"rel_peclet": 1.5}, "rel_peclet"), ({"gap": float("inf")}, "gap")):
        args = {"gap": 2.0, "depth": 10.0, **kwargs}
        with pytest.raises(ValueError, match=match):
            peclet_tolerance(args.pop("gap"), args.pop("depth"), **args)


def _deep(rng, gap, creep, sd, tau):
    """COM series of a flow 22 d_s deep (t = 0 .. 3000, every 10), ``gap`` d_s apart, each
    centre creeping outwards at ``creep`` d_s per unit time, AR(1) noise."""
    t = np.arange(0.0, 3000.0, 10.0)
    return t, {"small": 11.0 - gap / 2 - creep * t + ar1(rng, t.size, sd, tau),
               "large": 11.0 + gap / 2 + creep * t + ar1(rng, t.size, sd, tau)}


def test_peclet_tolerance_rejects_the_creep_that_the_gap_tolerance_passes():
    """A deep, nearly saturated flow (gap 9 d_s of 22: P_s ~ 8): each centre creeping 0.6 d_s
    over the run takes P_s from 8 to 13 (eq. 7). 10 % of the gap (0.9 d_s) lets most such runs
    pass; 10 % of P_s (~0.16 d_s) none; and a still flow with quiet centres (AR(1) sd 0.05 d_s:
    a box 4-9x the 10 x 5 d_s one) passes the P_s tolerance nearly always. (With the 10 x 5
    box's noise, sd ~0.1-0.15 d_s, it rejects most still runs too: benchmarks/steady_tolerance.py.)"""
    from compare.steady import peclet_tolerance

    tol, p = peclet_tolerance(9.0, 22.0)
    assert 0.12 < tol < 0.2 and 7 < p < 9
    rng = np.random.default_rng(1)
    creeping = [_deep(rng, 9.0, 0.6 / 3000, 0.05, 5) for _ in range(20)]
    assert sum(steady_state(t, y).steady for t, y in creeping) >= 10
    assert sum(steady_state(t, y, tolerance=tol).steady for t, y in creeping) <= 1
    still = [_deep(rng, 9.0, 0.0, 0.05, 5) for _ in range(20)]
    assert sum(steady_state(t, y, tolerance=tol).steady for t, y in still) >= 18

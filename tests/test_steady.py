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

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


def test_tolerance_accepts_tiny_drift():
    t = np.arange(0, 500.0, 1.0)
    y = 5 - 1e-6 * t  # noiseless, tiny drift: significant, but below tolerance
    assert not steady_state(t, {"s": y}).steady
    assert steady_state(t, {"s": y}, tolerance=1e-3).steady


@pytest.mark.parametrize("kwargs, match", [
    ({"n_blocks": 2}, "n_blocks"), ({"alpha": 0.0}, "alpha"), ({"min_tail": 1.5}, "min_tail"),
    ({"t": np.arange(5.0)}, "t"), ({"series": {"s": np.ones(99)}}, "series"),
])
def test_bad_input(kwargs, match):
    args = {"t": np.arange(100.0), "series": {"s": np.ones(100)}}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        steady_state(args.pop("t"), args.pop("series"), **args)

"""Recovery and coverage of the P_s fit (eq. 7) and of the saturation fit (eq. 13)."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from compare.fit import fit_peclet, fit_saturation, saturation_curve
from continuum import steady_profile


def correlated_noise(rng, n, sd, ell):
    """White noise smoothed by a Gaussian of ``ell`` points (as coarse-graining does), std sd."""
    e = gaussian_filter1d(rng.normal(0, 1, n + 200), ell, mode="wrap")[100:-100]
    return e / e.std() * sd if ell else e


def ar1_noise(rng, n, sd, tau):
    a = np.exp(-1.0 / tau)
    w = rng.normal(0, 1, n + 100)
    e = np.zeros_like(w)
    for i in range(1, w.size):
        e[i] = a * e[i - 1] + np.sqrt(1 - a * a) * w[i]
    return e[100:] * sd


def test_recovers_peclet_without_noise():
    z = np.linspace(0, 1, 151)
    for p, phi0 in [(0.5, 0.5), (2.8, 0.5), (7.35, 0.5), (7.35, 0.62), (40.0, 0.5)]:
        fit = fit_peclet(z, steady_profile(z, phi0, p))
        assert fit.peclet == pytest.approx(p, rel=1e-4)
        assert fit.phi0 == pytest.approx(phi0, abs=1e-3)
        assert fit.ci95[0] <= fit.peclet <= fit.ci95[1]


# (P_s, phi0): phi0 = 0.5 is the full-depth scaling zhat_f; 0.65 mimics zhat_d, where the
# dense layer below s_d holds more small particles.
CASES = [(7.35, 0.5), (3.0, 0.65)]


@pytest.mark.parametrize("peclet, phi0", CASES)
@pytest.mark.parametrize("noise", ["iid", "coarse-grained", "ar1"])
def test_interval_covers_truth_in_90_of_100_trials(peclet, phi0, noise):
    n = 150
    z = np.linspace(0, 1, n)
    rng = np.random.default_rng(2012)
    truth = steady_profile(z, phi0, peclet)
    covered, wider = 0, 0
    for _ in range(100):
        if noise == "iid":
            eps, ell = rng.normal(0, 0.03, n), None
        elif noise == "coarse-grained":  # width 0.5 d_s over a 15 d_s flow, 0.1 d_s grid
            eps, ell = correlated_noise(rng, n, 0.03, 5), 5 / (n - 1)
        else:  # unknown correlation length: the fit has to find it
            eps, ell = ar1_noise(rng, n, 0.03, 4), None
        fit = fit_peclet(z, truth + eps, correlation_length=ell)
        covered += fit.ci95[0] <= peclet <= fit.ci95[1]
        wider += (fit.ci95[1] - fit.ci95[0]) >= 0.999 * (fit.ci95_iid[1] - fit.ci95_iid[0])
    assert covered >= 90, f"covered {covered}/100"
    if noise != "iid":
        assert wider >= 95  # correlated points: the honest interval is the wider one


def test_naive_interval_undercovers_correlated_noise():
    """Why the honest interval is needed: curve_fit-style intervals miss far too often."""
    n = 150
    z = np.linspace(0, 1, n)
    rng = np.random.default_rng(7)
    miss = 0
    for _ in range(60):
        y = steady_profile(z, 0.5, 7.35) + correlated_noise(rng, n, 0.03, 5)
        lo, hi = fit_peclet(z, y).ci95_iid
        miss += not lo <= 7.35 <= hi
    assert miss > 15


def test_blocks_interval_covers_truth():
    n, nb = 120, 6
    z = np.linspace(0, 1, n)
    rng = np.random.default_rng(11)
    covered = 0
    for _ in range(100):
        blocks = steady_profile(z, 0.5, 7.35) + np.array(
            [correlated_noise(rng, n, 0.04, 4) for _ in range(nb)])
        fit = fit_peclet(z, blocks)
        assert fit.method == "blocks" and fit.block_peclets.shape == (nb,)
        covered += fit.ci95[0] <= 7.35 <= fit.ci95[1]
    assert covered >= 90


def test_fit_peclet_bad_input():
    z = np.linspace(0, 1, 20)
    y = steady_profile(z, 0.5, 5.0)
    with pytest.raises(ValueError, match="phi"):
        fit_peclet(z, y[:-1])
    with pytest.raises(ValueError, match="zhat"):
        fit_peclet(z * 2, y)
    with pytest.raises(ValueError, match="phi0"):
        fit_peclet(z, y, phi0=1.2)
    with pytest.raises(ValueError, match="method"):
        fit_peclet(z, y, method="bootstrap")
    with pytest.raises(ValueError, match="finite"):
        fit_peclet(z, np.where(z > 0.5, np.nan, y))


def test_saturation_recovers_paper_values():
    r = np.round(np.arange(1.1, 2.01, 0.1), 1)
    exact = fit_saturation(r, saturation_curve(r, 7.35, 5.21))
    assert exact.p_max == pytest.approx(7.35, rel=1e-6) and exact.k == pytest.approx(5.21, rel=1e-6)
    rng = np.random.default_rng(3)
    covered = [0, 0]
    for _ in range(100):
        sd = 0.3
        p = saturation_curve(r, 7.35, 5.21) + rng.normal(0, sd, r.size)
        fit = fit_saturation(r, p, stderr=np.full(r.size, sd))
        covered[0] += fit.ci95_p_max[0] <= 7.35 <= fit.ci95_p_max[1]
        covered[1] += fit.ci95_k[0] <= 5.21 <= fit.ci95_k[1]
    assert min(covered) >= 88, covered  # Wald intervals of a nonlinear fit: near nominal


def test_saturation_bad_input():
    with pytest.raises(ValueError, match="size_ratios"):
        fit_saturation([1.0, 1.5, 2.0], [0.0, 5.0, 7.0])
    with pytest.raises(ValueError, match="3 distinct"):
        fit_saturation([1.5, 1.5, 2.0], [5.0, 5.0, 7.0])
    with pytest.raises(ValueError, match="ci95"):
        fit_saturation([1.2, 1.5, 2.0], [5.0, 6.0, 7.0], ci95=[[1, 0]] * 3)


def test_saturation_on_the_plateau_reports_k_not_identified():
    """All ratios on the plateau (the quick run's 1.7-2.0): k has no upper bound. The old fit
    gave k = 33 +- 1e7 (or scipy's 'maximum evaluations' RuntimeError); now (low, inf)."""
    r = np.array([1.7, 1.8, 1.9, 2.0])
    for y in ([10.0, 10.0, 10.0, 10.0], [10.9, 10.0, 10.5, 10.2]):
        y = np.array(y)
        fit = fit_saturation(r, y, ci95=np.column_stack([y - 0.7, y + 0.7]))
        assert fit.k_identified is False
        assert fit.ci95_k[1] == np.inf and 0 <= fit.ci95_k[0] < 5
        assert np.isfinite(fit.k) and fit.k > 0
        assert fit.ci95_p_max[0] <= y.mean() <= fit.ci95_p_max[1] < 20  # the plateau is known
        assert fit.p_max == pytest.approx(y.mean(), abs=0.5)
    # well-sampled curvature: identified, finite Wald intervals (as before)
    r = np.round(np.arange(1.1, 2.01, 0.1), 1)
    fit = fit_saturation(r, saturation_curve(r, 7.35, 5.21), stderr=np.full(r.size, 0.2))
    assert fit.k_identified and np.all(np.isfinite(fit.ci95_k)) and fit.ci95_k[1] - fit.ci95_k[0] < 3


def test_saturation_optimiser_failure_is_a_clear_valueerror(monkeypatch):
    import compare.fit as F

    def fail(*a, **k):
        raise RuntimeError("Optimal parameters not found: Number of calls to function has reached maxfev = 20000.")

    monkeypatch.setattr(F.optimize, "curve_fit", fail)
    r = np.round(np.arange(1.1, 2.01, 0.1), 1)
    with pytest.raises(ValueError, match="eq. \\(13\\).*failed.*maxfev"):
        fit_saturation(r, saturation_curve(r, 7.35, 5.21))

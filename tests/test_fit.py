"""Recovery and coverage of the P_s fit (eq. 7) and of the saturation fit (eq. 13)."""

import numpy as np
import pytest
from scipy import stats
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


def _ar1_blocks(rng, z, nt, nb, tau, sd):
    """Profile perturbations smooth in z (4 points) and AR(1) in time (tau samples), averaged
    over nb consecutive time blocks of nt // nb samples: blocks whose means are correlated."""
    a = np.exp(-1.0 / tau)
    w = gaussian_filter1d(rng.normal(0, 1, (nt + 50, z.size)), 4, axis=1, mode="wrap")
    w /= w.std()
    e = np.zeros((nt, z.size))
    x = w[0]
    for i in range(1, nt + 50):
        x = a * x + np.sqrt(1 - a * a) * w[i]
        if i >= 50:
            e[i - 50] = x
    return sd * e.reshape(nb, nt // nb, z.size).mean(axis=1)


def test_block_correlations_of_ar1_block_means():
    from compare.fit import block_correlations

    rho = block_correlations(5, 0.5)  # blocks two correlation times long
    assert rho[0] == 1 and rho[1] == pytest.approx(0.329, abs=2e-3)
    assert np.all(np.diff(rho) < 0) and np.all(block_correlations(4, 0.0)[1:] == 0)
    # check against simulation: lag-1 correlation of means of 40-sample blocks, tau = 20
    rng = np.random.default_rng(0)
    a, n = np.exp(-1 / 20), 400_000
    x = np.empty(n)
    x[0] = 0.0
    w = rng.normal(0, np.sqrt(1 - a * a), n)
    for i in range(1, n):
        x[i] = a * x[i - 1] + w[i]
    m = x.reshape(-1, 40).mean(axis=1)
    assert np.corrcoef(m[:-1], m[1:])[0, 1] == pytest.approx(block_correlations(2, 0.5)[1], abs=0.05)


@pytest.mark.parametrize("n_blocks", [5, 3])
def test_correlated_blocks_interval_covers_truth(n_blocks):
    """Truth known, blocks correlated in time (tau = 30 samples; 200 samples in 5 blocks of 40
    or, merged as fit_profiles does for blocks shorter than 2 tau, 3 blocks). Measured over
    100 seeded trials: the uncorrected 5-block interval covers 86, the AR(1)-corrected one 96."""
    z = np.linspace(0, 1, 100)
    truth = steady_profile(z, 0.5, 7.35)
    rng = np.random.default_rng(2012)
    nt = 200 if n_blocks == 5 else 198
    covered = 0
    for _ in range(100):
        blocks = truth + _ar1_blocks(rng, z, nt, n_blocks, 30, 0.05)
        fit = fit_peclet(z, blocks, method="blocks", block_tau=30 / (nt / n_blocks))
        covered += fit.ci95[0] <= 7.35 <= fit.ci95[1]
        assert fit.n_eff < n_blocks  # correlated blocks count as fewer
    assert covered >= 90, covered


def test_identical_blocks_do_not_give_a_zero_width_interval():
    """A flow that stopped: every block the same profile. The block spread is 0; the interval
    falls back to the mean profile's own least-squares error."""
    z = np.linspace(0, 1, 120)
    rng = np.random.default_rng(5)
    one = steady_profile(z, 0.5, 7.35) + correlated_noise(rng, z.size, 0.02, 3)
    fit = fit_peclet(z, np.tile(one, (5, 1)))
    assert np.ptp(fit.block_peclets) == 0
    lo, hi = fit.ci95
    assert hi - lo > 0
    assert fit.stderr == pytest.approx((fit.ci95_iid[1] - fit.ci95_iid[0]) / 2
                                       / stats.t.ppf(0.975, z.size - 1), rel=1e-6)
    assert (hi - lo) / 2 == pytest.approx(stats.t.ppf(0.975, 4) * fit.stderr, rel=1e-6)  # t, 4 dof


def _run_with_com_noise(tau, seed=0):
    """A steady synthetic (t, z) run (P_s 7.35 on 1 <= z <= 21) whose centres of mass
    fluctuate as AR(1) with correlation time ``tau`` [t]; t = 0 .. 995 every 5."""
    import xarray as xr
    from scipy.special import expit

    rng = np.random.default_rng(seed)
    z = np.arange(-2.0, 26.0, 0.1)
    t = np.arange(0.0, 1000.0, 5.0)
    b, s = 1.0, 21.0
    zhat = np.clip((z - b) / (s - b), 0, 1)
    vol = 0.58 * (expit((z - b + 0.5) / 0.2) - expit((z - s - 0.5) / 0.2)) + 1e-3
    phi = np.clip(steady_profile(zhat, 0.5, 7.35)[None] + 0.01 * rng.normal(size=(t.size, z.size)), 0, 1)
    stress = 30.0 * np.clip((s - z) / (s - b), 0, 1)

    def com():
        a = np.exp(-5.0 / tau) if tau > 0 else 0.0
        x = np.zeros(t.size)
        for i in range(1, t.size):
            x[i] = a * x[i - 1] + np.sqrt(1 - a * a) * rng.normal()
        return 0.05 * x

    full = lambda v: np.broadcast_to(v, (t.size, z.size)).copy()  # noqa: E731
    ds = xr.Dataset({"volume": (("t", "z"), full(vol)), "volume_small": (("t", "z"), phi * vol),
                     "volume_large": (("t", "z"), (1 - phi) * vol),
                     "density": (("t", "z"), full(vol * 6 / np.pi)), "stress_zz": (("t", "z"), full(stress)),
                     "com_small": ("t", 8.0 + com()), "com_large": ("t", 14.0 + com())},
                    coords={"t": t, "z": z}, attrs={"width": 0.5, "size_ratio": 2.0})
    ds["phi"] = ds.volume_small / ds.volume
    return ds


def test_fit_profiles_merges_blocks_shorter_than_two_correlation_times():
    from compare.fit import fit_profiles

    fast = fit_profiles(_run_with_com_noise(0.0), window=(500.0, 995.0))
    assert fast["n_blocks_used"] == 5 and fast["f"].block_peclets.size == 5
    slow = fit_profiles(_run_with_com_noise(100.0), window=(500.0, 995.0))
    assert 40 < slow["tau"] < 250
    # 495 time units, tau ~ 100: at most 2 blocks of >= 2 tau
    assert slow["n_blocks_used"] == max(2, int(495 // (2 * slow["tau"])))
    assert slow["f"].block_peclets.size == slow["n_blocks_used"] < 5
    assert slow["f"].method == "blocks"

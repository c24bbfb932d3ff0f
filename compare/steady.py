"""When is a run steady? The centre-of-mass test of the paper's Fig. 3, made quantitative.

The paper judges steady state by eye: the centres of mass (COM) of the small and large
particles stop moving. Here: for candidate start times t_k (from the first output time up
to ``1 - min_tail`` of the run), the tail ``t >= t_k`` of each COM series is cut into
``n_blocks`` consecutive blocks. The noise of a block mean is the larger of (a) the run's
last ``noise_tail`` (half, by default): its long-run variance, the larger of the mean square
successive difference of its block means (blind to a linear drift) and its windowed
autocorrelation sum (an AR(1)-style correction for slow wandering), scaled to the block
length; and (b) the candidate window's own scatter of block means about their line. Two
drift measures: the linear trend's total change over the window, and the first block
against the rest (which catches a saturating approach). A window is steady when, for every
series, (1) neither is significant (t tests, ``n_blocks - 1`` dof, Bonferroni) and (2) the
drift is *shown* to be within ``tolerance`` (default 10 % of the gap between the centres of mass, at least 0.1 d_s): its upper confidence bound
``|drift| + q se`` is at most ``tolerance`` (an equivalence test). (2) stops a slow monotone
creep from passing merely because the noise is large. The run is steady from the first such
t_k; if there is none, it is reported as not steady, naming the series, the criterion it
failed and the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

__all__ = ["SteadyState", "NotSteadyError", "peclet_tolerance", "steady_keywords", "steady_state", "steady_window"]


class NotSteadyError(RuntimeError):
    """The run never reached a steady state by the COM test: do not fit its profiles."""


@dataclass(frozen=True)
class SteadyState:
    """Result of :func:`steady_state` (read-only).

    Attributes
    ----------
    steady : bool
        Whether a steady tail was found.
    t_steady : float
        Start of the steady tail [units of t]; NaN when not steady.
    window : (float, float)
        The averaging window (t_steady, last time); NaNs when not steady.
    drift : dict
        Per series: the drift over the tail at t_steady, or at the last candidate when not
        steady: the trend's total change (slope * tail duration) or the first block's mean
        minus the rest's, whichever has the larger upper bound.
    noise : dict
        Per series: the standard deviation of one block mean.
    p_value : dict
        Per series: the p-value of the drift tests at that candidate.
    upper : dict
        Per series: the upper confidence bound of |drift| (compared with ``tolerance``).
    tolerance : float
        The tolerance the drifts were held to.
    reason : str
        A sentence for reports.
    """

    steady: bool
    t_steady: float
    window: tuple
    drift: dict = field(default_factory=dict)
    noise: dict = field(default_factory=dict)
    p_value: dict = field(default_factory=dict)
    reason: str = ""
    upper: dict = field(default_factory=dict)
    tolerance: float = np.nan

    def require(self):
        """Return self if steady, else raise :class:`NotSteadyError` with the reason."""
        if not self.steady:
            raise NotSteadyError(self.reason)
        return self


def _block_means(t, y, n_blocks):
    edges = np.linspace(0, t.size, n_blocks + 1).round().astype(int)
    tb = np.array([t[a:b].mean() for a, b in zip(edges[:-1], edges[1:])])
    yb = np.array([y[a:b].mean() for a, b in zip(edges[:-1], edges[1:])])
    return tb, yb, t.size / n_blocks


def _acf_long_run_variance(y):
    """Long-run variance per sample, sigma^2 (1 + 2 sum_k rho_k), of the detrended ``y``.

    The autocorrelation sum is cut by Sokal's automatic window (the first M >= 5 tau_int(M)),
    so a slow wander with a correlation time of many samples is counted (the MSSD of a few
    block means misses it when the blocks are not much longer than that time).
    """
    n = y.size
    x = np.arange(n, dtype=float)
    r = y - np.polyval(np.polyfit(x, y, 1), x)
    c0 = float(r @ r) / n
    if c0 <= 0:
        return 0.0
    f = np.fft.rfft(r, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[:n] / n
    rho = acov / acov[0]
    tau = 0.5
    for m in range(1, n // 2):
        tau += rho[m]
        if m >= 5 * tau:
            break
    return c0 * max(2.0 * tau, 1.0)


def _long_run_variance(y, n_blocks):
    """Variance per sample of the fluctuations, from ``y`` (the run's final tail).

    The larger of two estimates: the mean square successive difference of the block means
    (blind to a linear drift), ``var(block mean) * block length``; and the windowed
    autocorrelation sum of the linearly detrended series (an AR(1)-style correction for
    fluctuations slower than the sampling, which the MSSD of correlated blocks understates).
    """
    t = np.arange(y.size, dtype=float)
    _, yb, m = _block_means(t, y, n_blocks)
    mssd = float(np.mean(np.diff(yb) ** 2)) / 2.0
    return max(mssd * m, _acf_long_run_variance(y))


@dataclass(frozen=True)
class _Tail:
    """The drift test of one series over one candidate window."""

    drift: float       # the larger of (trend's total change, first block - rest) [series units]
    se: float          # its standard error
    upper: float       # upper confidence bound of |drift| (the larger over both measures)
    noise: float       # standard deviation of one block mean
    p: float           # p-value of "no drift" (Bonferroni over both measures)
    trend: float       # the linear trend's total change over the window
    trend_se: float
    first: float       # first block's mean minus the rest's
    first_se: float

    def failed(self, alpha, tolerance):
        """The criteria this window fails: 'drift' (significant), 'tolerance' (not bounded)."""
        out = []
        if not self.p > alpha:
            out.append("drift")
        if not self.upper <= tolerance:
            out.append("tolerance")
        return out


def _tail_test(t, y, n_blocks, lrv, alpha):
    """Drift of one tail: the linear trend's total change, and the first block against the rest.

    Block noise: the run's final-tail estimate (``lrv``, scaled to the block length) for the
    significance tests (two t tests, n_blocks - 1 dof, Bonferroni); for the upper bound the
    larger of that and the scatter of this window's block means about their line (n_blocks -
    2 dof), so a window noisier than the end of the run does not borrow the end's smaller
    noise. The upper bound of |drift|
    is |drift| + q se with q the one-sided t quantile at alpha / 2 (two measures), i.e. a
    TOST equivalence bound to compare with the tolerance.
    """
    tb, yb, m = _block_means(t, y, n_blocks)
    sd_final = np.sqrt(max(lrv, 0.0) / m)
    dof = n_blocks - 1
    dtb = tb - tb.mean()
    sxx = float(dtb @ dtb)
    slope = float(dtb @ (yb - yb.mean()) / sxx)
    resid = yb - yb.mean() - slope * dtb
    sd_here = float(np.sqrt(resid @ resid / (n_blocks - 2)))
    sd = max(sd_final, sd_here)
    span = t[-1] - t[0]
    trend = slope * span
    trend_se = sd * span / np.sqrt(sxx)
    first = float(yb[0] - yb[1:].mean())
    first_se = sd * np.sqrt(1.0 + 1.0 / (n_blocks - 1))
    # significance with the final tail's noise (a saturating approach inflates this window's
    # scatter about a line, which would weaken the test); the bound with the larger noise
    if sd_final == 0:
        p = 1.0 if trend == 0 and first == 0 else 0.0
    else:
        z = max(abs(trend) / trend_se, abs(first) / first_se) * sd / sd_final
        p = min(1.0, 2.0 * 2.0 * float(stats.t.sf(z, dof)))
    q = float(stats.t.ppf(1.0 - alpha / 2.0, dof))
    up_trend = abs(trend) + q * trend_se
    up_first = abs(first) + q * first_se
    if up_first > up_trend:
        drift, se, upper = first, first_se, up_first
    else:
        drift, se, upper = trend, trend_se, up_trend
    return _Tail(float(drift), float(se), float(upper), float(sd), float(p), float(trend),
                 float(trend_se), first, float(first_se))


def _describe(name, tail, crit, alpha, tolerance):
    what = {"drift": f"significant drift (p = {tail.p:.2g} <= alpha = {alpha:g})",
            "tolerance": (f"drift not shown to be within the tolerance (|drift| + q se = "
                          f"{tail.upper:.3g} > tolerance = {tolerance:g})")}
    return (f"{name!r} fails {' and '.join(what[c] for c in crit)}: trend {tail.trend:+.3g} "
            f"+- {tail.trend_se:.2g}, first block - rest {tail.first:+.3g} +- {tail.first_se:.2g}, "
            f"block noise {tail.noise:.2g}")


REL_TOLERANCE = 0.1
#: Floor of the default tolerance [d_s]: at size ratio 1 the centres of mass do not separate,
#: 10 % of their (chance) gap is ~0.01 d_s and no run could pass (docs/extremes.md).
MIN_TOLERANCE = 0.1


def peclet_tolerance(gap, depth, *, phi0=0.5, rel_peclet=0.1, min_tolerance=MIN_TOLERANCE, max_peclet=200.0):
    """The drift of a centre of mass that is a change of ``rel_peclet`` in P_s, by eq. (7).

    The default tolerance of :func:`steady_state` is 10 % of the gap between the centres of
    mass. Where P_s saturates the gap hardly moves with it (eq. 7: d log gap / d log P_s is
    0.98 at P_s = 1, 0.66 at 4.5, 0.43 at 7, 0.26 at 10), so 10 % of the gap allows ~23 % in
    P_s at P_s = 7. This sets the tolerance from P_s instead: P_s is the value whose eq. (7)
    profile over ``depth`` has the gap ``gap`` (both [d_s]), and the tolerance is the smaller
    change of the two centres of mass when P_s changes by the fraction ``rel_peclet``:
    ``rel_peclet * P * min(|dz_small/dP|, |dz_large/dP|) * depth``, at least
    ``min_tolerance`` (near size ratio 1 P_s -> 0 and so would the tolerance). A gap at or
    beyond eq. (7)'s at ``max_peclet`` is read as ``max_peclet``.

    Returns (tolerance [d_s], P_s).
    """
    from scipy.optimize import brentq

    from continuum.analytic import steady_centres_of_mass

    if not (np.isfinite(depth) and depth > 0):
        raise ValueError(f"depth = {depth!r}: must be finite and > 0 [d_s]")
    if not 0 < rel_peclet < 1:
        raise ValueError(f"rel_peclet = {rel_peclet!r}: must be in (0, 1)")
    if not np.isfinite(gap):
        raise ValueError(f"gap = {gap!r}: must be finite [d_s]")

    def scaled_gap(p):
        zs, zl = steady_centres_of_mass(phi0, p)
        return zl - zs

    g = gap / depth
    if g <= 0:
        return float(min_tolerance), 0.0
    peclet = max_peclet if g >= scaled_gap(max_peclet) else brentq(lambda p: scaled_gap(p) - g, 0.0, max_peclet,
                                                                     xtol=1e-6 * max(1.0, g))
    h = 1e-3 * max(peclet, 1e-3)
    lo = steady_centres_of_mass(phi0, max(peclet - h, 0.0))
    hi = steady_centres_of_mass(phi0, peclet + h)
    step = peclet + h - max(peclet - h, 0.0)
    slope = min(abs(hi[0] - lo[0]), abs(hi[1] - lo[1])) / step
    return max(rel_peclet * peclet * slope * depth, float(min_tolerance)), float(peclet)


def steady_keywords(profiles, steady, *, kappa=0.01):
    """Keywords for :func:`steady_state` from ``steady`` (a preset's ``steady`` dict), with its
    ``peclet_tolerance`` (a fraction of P_s) turned into the centre-of-mass ``tolerance`` of
    :func:`peclet_tolerance`: the gap over the run's last ``noise_tail`` (where
    :func:`steady_state` measures the gap for its own default) and the flow depth s_f - b
    (eqs. 11-12, ``kappa``) of the profiles averaged over it; phi0 from the profiles' attrs
    (``n_small``, ``n_large``, ``size_ratio``; else 1/2). Without a finite depth and gap (a
    flow without a surface) the default tolerance stays. An explicit ``tolerance`` wins."""
    from compare.bounds import flow_bounds
    from dem.profiles import time_average

    kw = dict(steady or {})
    rel = kw.pop("peclet_tolerance", None)
    if rel is not None and not (isinstance(rel, (int, float)) and 0 < rel < 1):
        raise ValueError(f"steady.peclet_tolerance = {rel!r}: must be a fraction of P_s in (0, 1)")
    if rel is None or "tolerance" in kw:
        return kw
    t = profiles.t.values
    t0 = float(t[0] + (1.0 - kw.get("noise_tail", 0.5)) * (t[-1] - t[0]))
    tail = profiles.sel(t=slice(t0, None))
    b = flow_bounds(time_average(profiles, t0, float(t[-1])), kappa=kappa)
    depth = float(b.s_f) - float(b.b)
    gap = float((tail["com_large"] - tail["com_small"]).mean())
    if not (math.isfinite(depth) and depth > 0 and math.isfinite(gap)):
        return kw
    a = profiles.attrs
    phi0 = 0.5
    if a.get("n_small") and "n_large" in a and a.get("size_ratio"):
        n_s, v_l = float(a["n_small"]), float(a["n_large"]) * float(a["size_ratio"]) ** 3
        phi0 = n_s / (n_s + v_l)
    kw["tolerance"] = peclet_tolerance(gap, depth, phi0=phi0, rel_peclet=rel,
                                       min_tolerance=kw.get("min_tolerance", MIN_TOLERANCE))[0]
    kw.pop("rel_tolerance", None)
    kw.pop("min_tolerance", None)
    return kw


def steady_state(t, series, *, n_blocks=8, alpha=0.05, min_tail=0.25, noise_tail=0.5,
                 tolerance=None, rel_tolerance=REL_TOLERANCE, min_tolerance=MIN_TOLERANCE,
                 n_candidates=40):
    """Find the time after which the centres of mass demonstrably stop drifting.

    A candidate window [t_k, end] is steady when, for every series, (1) no drift is
    significant (the trend's total change over the window and the first block against the
    rest, t tests on block means, Bonferroni) **and** (2) the drift is shown to be smaller
    than ``tolerance``: its upper confidence bound ``|drift| + q se`` (q: one-sided t
    quantile at alpha / 2, n_blocks - 1 dof) is at most ``tolerance``. (2) is what stops a
    slow monotone creep from passing as steady merely because the noise hides it: large
    noise widens the bound, and the run is then called not steady ("run longer") instead.

    Parameters
    ----------
    t : array_like, shape (nt,)
        Output times, strictly increasing.
    series : mapping of str to array_like (nt,), or array_like (nt,) or (k, nt)
        COM series, e.g. ``{"small": com_small, "large": com_large}``, or an
        ``xarray.Dataset`` with ``com_small`` and ``com_large`` over ``t``.
    n_blocks : int
        Blocks per tail (>= 4).
    alpha : float
        Significance level of the drift test, in (0, 1).
    min_tail : float
        Shortest steady tail accepted, as a fraction of the run's duration, in (0, 1).
    noise_tail : float
        Fraction of the run, at its end, from which the noise of the block means is
        estimated (at least ``min_tail``): the larger of the mean square successive
        difference of its block means and its windowed autocorrelation sum (detrended).
        The candidate window's own scatter about its trend is used when larger.
    tolerance : float, optional
        The largest drift of a series over the window that counts as steady [units of the
        series: d_s for centres of mass], > 0; ``inf`` turns (2) off (statistics only, the
        behaviour before). Default: ``rel_tolerance`` times the gap between the centres of
        mass (the largest minus the smallest series mean over the final ``noise_tail``),
        but at least ``min_tolerance``; with a single series and no ``tolerance``, (2) is off.
    rel_tolerance : float
        Default 0.1. Why the COM gap: by eq. (7) the gap between the large and small
        centres of mass grows about in proportion to P_s while P_s is small (h = 10 d_s:
        gap 0.82, 1.52, 2.13, 3.26, 3.96 d_s at P_s = 1, 1.9, 2.8, 5, 7.35), so a drift of
        10 % of the gap is a bias of roughly 10-15 % in P_s at small ratios (more where
        P_s saturates, where P_s is weakly determined anyway). A weakly segregating run
        (ratio 1.1, gap ~1.5 d_s in the depth10 box) is held to ~0.15 d_s; the paper-depth
        ratio-2 run (gap 9.2 d_s) to ~0.9 d_s, above its stationary wander (+-0.15 d_s over a
        few hundred time units).
    min_tolerance : float
        Floor of the default tolerance [units of the series; default 0.1 d_s], >= 0. It
        matters only where the gap is below ``min_tolerance / rel_tolerance`` (1 d_s): near
        size ratio 1, where the centres of mass do not separate and 10 % of their chance gap
        (~0.01 d_s) is far below the noise, so no run could ever pass. A drift of 0.1 d_s is
        a P_s bias of about 0.12 at h = 10 d_s (gap 0.82 d_s per unit P_s at small P_s,
        above). An explicit ``tolerance`` is used as given.
    n_candidates : int
        Number of candidate start times.

    Returns
    -------
    SteadyState
        ``drift``: per series the drift (the measure with the larger upper bound), ``noise``:
        the block noise, ``p_value``, ``upper``: the upper bound of |drift|; at t_steady, or
        at the last candidate when not steady. ``reason`` names the series that failed, the
        criterion and the numbers.
    """
    if hasattr(series, "data_vars"):
        series = {k[4:]: series[k].values for k in ("com_small", "com_large") if k in series}
        if not series:
            raise ValueError("series: the Dataset has neither com_small nor com_large")
    if not isinstance(series, dict):
        arr = np.atleast_2d(np.asarray(series, dtype=float))
        series = {str(k): a for k, a in enumerate(arr)}
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 * n_blocks:
        raise ValueError(f"t: must be 1D with at least 2 * n_blocks = {2 * n_blocks} times, "
                         f"got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("t: must be finite and strictly increasing")
    data = {}
    for k, v in series.items():
        v = np.asarray(v, dtype=float)
        if v.shape != t.shape:
            raise ValueError(f"series[{k!r}]: shape {v.shape} does not match t {t.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"series[{k!r}]: must be finite")
        data[k] = v
    if isinstance(n_blocks, bool) or not isinstance(n_blocks, (int, np.integer)) or n_blocks < 4:
        raise ValueError(f"n_blocks = {n_blocks!r}: must be an integer >= 4")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha = {alpha!r}: must be in (0, 1)")
    if not 0 < min_tail < 1:
        raise ValueError(f"min_tail = {min_tail!r}: must be in (0, 1)")
    if not 0 < noise_tail <= 1:
        raise ValueError(f"noise_tail = {noise_tail!r}: must be in (0, 1]")
    if tolerance is not None and not tolerance > 0:
        raise ValueError(f"tolerance = {tolerance!r}: must be > 0 (inf: no tolerance test)")
    if not 0 < rel_tolerance:
        raise ValueError(f"rel_tolerance = {rel_tolerance!r}: must be > 0")
    if not 0 <= min_tolerance < np.inf:
        raise ValueError(f"min_tolerance = {min_tolerance!r}: must be finite and >= 0")
    span = t[-1] - t[0]
    k_final = int(np.searchsorted(t, t[-1] - max(min_tail, noise_tail) * span))
    if t.size - k_final < 2 * n_blocks:
        raise ValueError(f"min_tail = {min_tail!r}: the final tail holds {t.size - k_final} "
                         f"times, fewer than 2 * n_blocks = {2 * n_blocks}")
    lrv = {k: _long_run_variance(v[k_final:], n_blocks) for k, v in data.items()}
    if tolerance is None:
        if len(data) >= 2:
            means = [float(v[k_final:].mean()) for v in data.values()]
            tolerance = max(rel_tolerance * (max(means) - min(means)), float(min_tolerance))
            if not tolerance > 0:
                raise ValueError("tolerance: the centres of mass coincide (no gap to scale "
                                 "rel_tolerance by) and min_tolerance = 0; give an absolute "
                                 "tolerance")
        else:
            tolerance = np.inf
    cands = t[0] + np.linspace(0.0, 1.0 - min_tail, n_candidates) * span
    last = None
    for tk in cands:
        k0 = int(np.searchsorted(t, tk))
        if t.size - k0 < 2 * n_blocks:
            break
        res = {k: _tail_test(t[k0:], v[k0:], n_blocks, lrv[k], alpha) for k, v in data.items()}
        last = (t[k0], res)
        if all(not r.failed(alpha, tolerance) for r in res.values()):
            ts = float(t[k0])
            worst = max(res, key=lambda k: res[k].upper)
            return SteadyState(
                steady=True, t_steady=ts, window=(ts, float(t[-1])),
                drift={k: r.drift for k, r in res.items()}, noise={k: r.noise for k, r in res.items()},
                p_value={k: r.p for k, r in res.items()}, upper={k: r.upper for k, r in res.items()},
                tolerance=float(tolerance),
                reason=(f"steady from t = {ts:g}: over [{ts:g}, {t[-1]:g}] no centre of mass "
                        f"drifts beyond its noise (p > {alpha:g}) and every drift is within "
                        f"{tolerance:g} (largest bound {res[worst].upper:.3g}, {worst!r})"),
            )
    tk, res = last if last is not None else (t[0], {})
    if res:
        failing = {k: r.failed(alpha, tolerance) for k, r in res.items()}
        parts = [_describe(k, res[k], c, alpha, tolerance) for k, c in failing.items() if c]
        why = (f"not steady: even over the last {min_tail:.0%} of the run (t >= {tk:g}) "
               + "; ".join(parts) + "; run longer")
    else:
        why = "not steady: too few times"
    return SteadyState(
        steady=False, t_steady=np.nan, window=(np.nan, np.nan),
        drift={k: r.drift for k, r in res.items()}, noise={k: r.noise for k, r in res.items()},
        p_value={k: r.p for k, r in res.items()}, upper={k: r.upper for k, r in res.items()},
        tolerance=float(tolerance), reason=why,
    )


def steady_window(profiles, **kwargs):
    """Steady state of a :func:`dem.profiles` Dataset, raising :class:`NotSteadyError` if none.

    Returns the :class:`SteadyState`; its ``window`` is the default averaging window.
    """
    return steady_state(profiles.t.values, profiles, **kwargs).require()


# --------------------------------------------------------------------------- segcal profiles
def _figures_dir(run_dir, out_dir):
    import os

    return out_dir if out_dir is not None else os.path.join(os.fspath(run_dir), "figures")


def profiles_command(run_dir, *, width=0.5, dz=0.1, kappa=0.01, recompute=False,
                     out_dir=None, echo=print):
    """``segcal profiles RUN_DIR``: coarse-grain, test for steady state, write Figs. 3 and 5.

    Returns (profiles Dataset, SteadyState, bounds Dataset of the averaging window).
    """
    from compare.bounds import flow_bounds
    from compare.figures import fig3_com, fig5_volume_fractions
    from dem.profiles import PROFILES_FILE, time_average
    import os

    from dem.profiles import profiles as dem_profiles

    ds = dem_profiles(run_dir, width=width, dz=dz, recompute=recompute)
    t = ds.t.values
    echo(f"{run_dir}: {ds.sizes['t']} snapshots, t = {t[0]:g} .. {t[-1]:g}, "
         f"{ds.sizes['z']} heights, width {width:g} d_s, stress from {ds.attrs.get('stress_source')}"
         f" -> {os.path.join(os.fspath(run_dir), PROFILES_FILE)}")
    try:
        st = steady_state(t, ds)
        why = st.reason
    except ValueError as err:  # too short a series to judge
        st, why = None, f"cannot judge steady state: {err}"
    if st is not None and st.steady:
        window = st.window
        echo(st.reason)
    else:
        window = (float(t[0] + 0.75 * (t[-1] - t[0])), float(t[-1]))
        echo(("NOT STEADY: " + why) if st is not None else why)
        echo(f"(averages below are over the last quarter, t = {window[0]:g} .. {window[1]:g})")
    avg = time_average(ds, *window)
    bounds = flow_bounds(avg, kappa=kappa)
    b, s_f, s_d = float(bounds.b), float(bounds.s_f), float(bounds.s_d)
    echo(f"base b = {b:.3f}, free surface s_f = {s_f:.3f}, dense surface s_d = {s_d:.3f} d_s "
         f"(eqs. 11-12, kappa = {kappa:g})")
    h = s_f - b
    for key in ("small", "large", "all"):
        com = float(avg[f"com_{key}"])
        echo(f"centre of mass ({key}): {com:.3f} d_s, scaled (z - b) / (s_f - b) = {(com - b) / h:.3f}")
    ratio = float(ds.attrs.get("size_ratio", 1.0) or 1.0)
    fdir = _figures_dir(run_dir, out_dir)
    com = {ratio: {"t": t, **{k: (ds[f"com_{k}"].values - b) / h for k in ("small", "large", "all")}}}
    import matplotlib.pyplot as plt

    fig = fig3_com.plot(com, steady_time=st.t_steady if st is not None and st.steady else None,
                        average=window, out_dir=fdir)
    plt.close(fig)
    show = avg.sel(z=slice(b - 3.0, s_f + 4.0))
    fig = fig5_volume_fractions.plot(show.z.values, show.volume_small.values,
                                     show.volume_large.values, show.volume.values, s_d if np.isfinite(s_d) else s_f,
                                     base=b, surface=s_f, ratio=ratio, out_dir=fdir)
    plt.close(fig)
    echo(f"wrote {os.path.join(fdir, 'fig3_com.png')}, {os.path.join(fdir, 'fig5_volume_fractions.png')}")
    return ds, st, bounds

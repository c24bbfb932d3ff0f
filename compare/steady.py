"""When is a run steady? The centre-of-mass test of the paper's Fig. 3, made quantitative.

The paper judges steady state by eye: the centres of mass (COM) of the small and large
particles stop moving. Here: for candidate start times t_k (from the first output time up
to ``1 - min_tail`` of the run), the tail ``t >= t_k`` of each COM series is cut into
``n_blocks`` consecutive blocks; their means are close to independent when a block is
longer than the correlation time of the fluctuations. Their noise comes from the run's last
``noise_tail`` (half, by default): the long-run variance from the mean square successive
difference of its block means (which a linear drift does not inflate), scaled to the block
length. Two t tests
(``n_blocks - 1`` dof, Bonferroni-combined) look for drift: the slope of the block means,
and the first block against the rest (which catches a saturating approach). The run is
steady from the first t_k at which no series drifts significantly (or drifts by less than
``tolerance``); if there is none, it is reported as not steady.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

__all__ = ["SteadyState", "NotSteadyError", "steady_state", "steady_window"]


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
        Per series: the fitted drift over the tail (slope * tail duration) at t_steady, or
        at the last candidate when not steady.
    noise : dict
        Per series: the standard deviation of the block means about the line.
    p_value : dict
        Per series: the p-value of the slope at that candidate.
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


def _long_run_variance(y, n_blocks):
    """Variance per sample of the fluctuations, from the block means of ``y`` (its final tail).

    The mean square successive difference of the block means is blind to a linear drift, so
    a drifting tail does not pass for noise: ``var(block mean) * block length``.
    """
    t = np.arange(y.size, dtype=float)
    _, yb, m = _block_means(t, y, n_blocks)
    mssd = float(np.mean(np.diff(yb) ** 2)) / 2.0
    return mssd * m


def _tail_test(t, y, n_blocks, lrv):
    """Drift of one tail: slope over the tail and first block against the rest.

    Returns (drift over the tail, block noise, p-value), the p-value the smaller of the two
    tests', doubled (Bonferroni), with a t distribution of n_blocks - 1 dof (the noise).
    """
    tb, yb, m = _block_means(t, y, n_blocks)
    sd = np.sqrt(max(lrv, 0.0) / m)
    dof = n_blocks - 1
    sxx = float(np.sum((tb - tb.mean()) ** 2))
    slope = float(np.sum((tb - tb.mean()) * (yb - yb.mean())) / sxx)
    first = float(yb[0] - yb[1:].mean())
    if sd == 0:
        p = 1.0 if slope == 0 and first == 0 else 0.0
    else:
        z1 = abs(slope) * np.sqrt(sxx) / sd
        z2 = abs(first) / (sd * np.sqrt(1.0 + 1.0 / (n_blocks - 1)))
        p = min(1.0, 2.0 * 2.0 * float(stats.t.sf(max(z1, z2), dof)))
    drift = slope * (t[-1] - t[0])
    if abs(first) > abs(drift):
        drift = first
    return float(drift), float(sd), p


def steady_state(t, series, *, n_blocks=8, alpha=0.05, min_tail=0.25, noise_tail=0.5,
                 tolerance=0.0, n_candidates=40):
    """Find the time after which the centres of mass stop drifting beyond their noise.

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
        estimated (at least ``min_tail``). Slow fluctuations of the centres of mass (a few
        hundred sqrt(d_s/g) in a small box) need a long stretch to be measured; the mean
        square successive difference is blind to linear and insensitive to slow trends, so
        a stretch that still holds the end of the transient only makes the test cautious.
    tolerance : float
        A drift smaller than this over the tail counts as steady whatever its p-value
        (units of the series; 0 = statistics only).
    n_candidates : int
        Number of candidate start times.

    Returns
    -------
    SteadyState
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
    if not tolerance >= 0:
        raise ValueError(f"tolerance = {tolerance!r}: must be >= 0")
    span = t[-1] - t[0]
    k_final = int(np.searchsorted(t, t[-1] - max(min_tail, noise_tail) * span))
    if t.size - k_final < 2 * n_blocks:
        raise ValueError(f"min_tail = {min_tail!r}: the final tail holds {t.size - k_final} "
                         f"times, fewer than 2 * n_blocks = {2 * n_blocks}")
    lrv = {k: _long_run_variance(v[k_final:], n_blocks) for k, v in data.items()}
    cands = t[0] + np.linspace(0.0, 1.0 - min_tail, n_candidates) * span
    last = None
    for tk in cands:
        k0 = int(np.searchsorted(t, tk))
        if t.size - k0 < 2 * n_blocks:
            break
        res = {k: _tail_test(t[k0:], v[k0:], n_blocks, lrv[k]) for k, v in data.items()}
        last = (t[k0], res)
        ok = all(p > alpha or abs(d) <= tolerance for d, _, p in res.values())
        if ok:
            ts = float(t[k0])
            return SteadyState(
                steady=True, t_steady=ts, window=(ts, float(t[-1])),
                drift={k: r[0] for k, r in res.items()}, noise={k: r[1] for k, r in res.items()},
                p_value={k: r[2] for k, r in res.items()},
                reason=(f"steady from t = {ts:g}: over [{ts:g}, {t[-1]:g}] no centre of mass "
                        f"drifts beyond its noise (p > {alpha:g})"),
            )
    tk, res = last if last is not None else (t[0], {})
    worst = max(res, key=lambda k: abs(res[k][0])) if res else None
    why = (f"not steady: even over the last {min_tail:.0%} of the run (t >= {tk:g}) the centre "
           f"of mass of {worst!r} drifts by {res[worst][0]:.3g} (noise {res[worst][1]:.2g}, "
           f"p = {res[worst][2]:.2g}); run longer" if worst else "not steady: too few times")
    return SteadyState(
        steady=False, t_steady=np.nan, window=(np.nan, np.nan),
        drift={k: r[0] for k, r in res.items()}, noise={k: r[1] for k, r in res.items()},
        p_value={k: r[2] for k, r in res.items()}, reason=why,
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

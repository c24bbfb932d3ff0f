"""Speed-accuracy trade of the continuum solver ``continuum.solve`` (eq. 6 in 1D, FiPy).

    d(phi)/dt - d/dz( S_r phi (1 - phi) ) = d/dz( D_r d(phi)/dz ),   z in [0, 1],
    no flux at z = 0 and z = 1,  phi(z, 0) = 0.5,  D_r = 1,  S_r = P_s.

For P_s in {1, 7.35, 100, 1000} every run reports, with its CPU and wall time:

- the transient error at t = 0.3 / S_r against a fine reference (max and L1 norms), the
  reference projected onto the run's cells as cell averages;
- the steady-state error at t_end against eq. (7): against the exact cell averages of
  eq. (7) (max and L1) and against eq. (7) at the cell centres (max); ``drift`` is
  max |phi(t_end) - phi(0.7 t_end)|, which shows the run is steady;
- ``over``: how far phi left [0, 1] at any output time; ``mass``: max |mean(phi) - 0.5|.

Runs, in three groups:

A  ``continuum.solve`` (FiPy), scheme ``auto``, time_tol 1e-4, nz = 50, 100, 200, 400, 800,
   to t_end;
B  the other schemes (central, upwind, exponential, powerlaw) at nz = 200, and at P_s = 1000
   the exponential scheme at nz = 100, 400, 800 (cell Peclet numbers 10, 2.5, 1.25), to
   t_end; these may crawl or give up, so they get a smaller CPU allowance (--probe-limit);
C  time control at nz = 200, scheme ``auto``, to t = 0.3 / S_r only: time_tol 1e-3, 1e-4,
   1e-5 and fixed dt = 0.03, 0.01, 0.003 / S_r (backward Euler's steady state does not
   depend on the step, so C measures the transient only).

``--quick``: group A at nz = 50 and 200 (200 only at P_s = 1000), no group B, group C with
time_tol 1e-3 and dt = 0.01 / S_r, peer at rtol 1e-4 and 1e-7.

Side by side, in the same run, the peer: a method-of-lines solution of the same finite-volume
equations (same cells, the same face fluxes as FiPy's ``central`` and ``upwind``), integrated
by ``scipy.integrate.solve_ivp`` (BDF, analytic tridiagonal Jacobian as a sparse matrix) at
rtol = atol = 1e-4, 1e-6, 1e-8. The matched-accuracy ratio compares each FiPy run with the
cheapest peer run of the same nz and flux that is at least as accurate; a second summary
compares the cheapest runs of each solver that meet 2e-3 (max) or 1e-3 (L1) in both the
transient and the steady state.

Reference (transient): the peer with the central flux at nz = 3200 and rtol = atol = 1e-10.
Its error is checked in the same run against nz = 1600 (space) and against rtol = 1e-8
(time); both differences are printed and must be far below the errors being measured.
Why this and not FiPy at nz = 1600 with a tight time_tol: at nz = 3200 the central flux has
a cell Peclet number of at most 0.31 here (second order, bounded), BDF at 1e-10 leaves a time
error near 1e-8, and it costs about a second per P_s, where FiPy would need minutes per P_s;
and it is a separate code path, so a FiPy defect (a stale stencil, a frozen LU solve) cannot
hide in its own reference.

    python benchmarks/continuum_trade.py            # about 7 CPU minutes
    python benchmarks/continuum_trade.py --quick    # about 1 CPU minute
    python benchmarks/continuum_trade.py --groups D # follow-up runs, about 3 CPU minutes

Writes benchmarks/out/continuum_trade.{csv,png}. Timings on a shared machine are noisy:
compare the ratios measured within one run, and CPU time (process time) over wall time.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per solve: FiPy and scipy alike
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import csv
import signal
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from continuum import solve, steady_profile  # noqa: E402
from continuum.mol import integrate  # noqa: E402
from continuum.solve import resolve_scheme  # noqa: E402

PHI0 = 0.5
D_R = 1.0
PECLETS = (1.0, 7.35, 100.0, 1000.0)
T_TRANSIENT = 0.3  # in units of 1 / S_r
REF_NZ, REF_CHECK_NZ, REF_TOL, REF_CHECK_TOL = 3200, 1600, 1e-10, 1e-8
OUT = ROOT / "benchmarks" / "out"


def t_end(S_r: float, D_r: float = D_R) -> float:
    """A time by which the uniform start is steady to ~1e-8.

    3 / S_r covers the shocks meeting (t = 1 / S_r) at large P_s; the slowest linear mode about
    eq. (7) decays at least as fast as D_r (pi^2 + P_s^2 / 4), which governs small P_s.
    """
    return max(3.0 / S_r, 20.0 / (D_r * (np.pi**2 + (S_r / D_r) ** 2 / 4)))


# ----------------------------------------------------------------------------- the peer


def peer_solve(S_r, D_r, phi0, times, nz, flux, tol):
    """Method of lines on the FiPy grid: ``continuum.mol`` (solve_ivp BDF, sparse Jacobian).

    Returns (phi at ``times``, shape (len(times), nz), number of RHS evaluations).
    """
    return integrate(S_r, D_r, np.full(nz, float(phi0)), np.asarray(times, dtype=float), flux, tol)


# ------------------------------------------------------------------------------- runs


class Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise Timeout


def _start_limit(limit):
    """Interrupt the run after ``limit`` seconds of this process's CPU time (SIGVTALRM), so
    that a shared, busy machine does not change which runs finish."""
    signal.signal(signal.SIGVTALRM, _alarm)
    signal.setitimer(signal.ITIMER_VIRTUAL, limit)


def _stop_limit():
    signal.setitimer(signal.ITIMER_VIRTUAL, 0)


@dataclass
class Row:
    Ps: float
    group: str
    solver: str  # fipy | peer
    scheme: str  # resolved scheme; "auto" runs are marked by auto=True
    auto: bool
    nz: int
    control: str  # tol=1e-4 | dt=0.01/S | rtol=1e-6
    steps: int = 0  # FiPy: accepted steps; peer: RHS evaluations
    sweeps: int = 0
    cpu_s: float = np.nan
    wall_s: float = np.nan
    tr_max: float = np.nan
    tr_L1: float = np.nan
    ss_max: float = np.nan
    ss_L1: float = np.nan
    ss_maxpt: float = np.nan
    drift: float = np.nan
    over: float = np.nan
    mass: float = np.nan
    status: str = "ok"
    extra: dict = field(default_factory=dict, repr=False)


def cell_means(fine: np.ndarray, nz: int) -> np.ndarray:
    """Averages over nz equal cells of a piecewise-constant profile on fine.size cells."""
    if fine.size % nz == 0:
        return fine.reshape(nz, fine.size // nz).mean(axis=1)
    mass = np.concatenate([[0.0], np.cumsum(fine) / fine.size])  # exact at the fine edges
    edges = np.arange(nz + 1) / nz
    return np.diff(np.interp(edges, np.arange(fine.size + 1) / fine.size, mass)) * nz


def steady_cell_means(nz: int, Ps: float) -> np.ndarray:
    """Exact cell averages of eq. (7): composite 10-point Gauss-Legendre on sub-cells no wider
    than 1 / (2 P_s), to round-off for the logistic (checked against its closed-form integral)."""
    sub = int(np.ceil(2.0 * Ps / nz)) + 1
    nodes, weights = np.polynomial.legendre.leggauss(10)
    h = 1.0 / (nz * sub)
    left = np.arange(nz * sub) * h
    z = left[:, None] + 0.5 * h * (nodes + 1.0)
    sub_means = 0.5 * (steady_profile(z, PHI0, Ps) @ weights)
    return sub_means.reshape(nz, sub).mean(axis=1)


def measure(row: Row, phi: np.ndarray, times: np.ndarray, ref: dict, Ps: float) -> None:
    """Fill the error, bound and mass columns of ``row`` from phi at ``times``."""
    nz = phi.shape[1]
    tr = phi[1] - cell_means(ref[Ps], nz)
    row.tr_max, row.tr_L1 = float(np.abs(tr).max()), float(np.abs(tr).mean())
    if times.size > 2:  # runs to t_end: times = 0, transient, 0.7 t_end, t_end
        ss = phi[-1] - steady_cell_means(nz, Ps)
        z = (np.arange(nz) + 0.5) / nz
        row.ss_max, row.ss_L1 = float(np.abs(ss).max()), float(np.abs(ss).mean())
        row.ss_maxpt = float(np.abs(phi[-1] - steady_profile(z, PHI0, Ps)).max())
        row.drift = float(np.abs(phi[-1] - phi[-2]).max())
    row.over = float(max(0.0, -phi.min(), phi.max() - 1.0))
    row.mass = float(np.abs(phi.mean(axis=1) - PHI0).max())


def run_times(S_r: float, full: bool) -> np.ndarray:
    if not full:
        return np.array([0.0, T_TRANSIENT / S_r])
    te = t_end(S_r)
    return np.array([0.0, T_TRANSIENT / S_r, 0.7 * te, te])


def _timed(row, limit, call):
    """Run ``call()`` under a CPU-time limit, recording its CPU and wall time on ``row``.

    Returns its result, or None with ``row.status`` saying why (a solve that gives up or runs
    out of time is a result, not a crash).
    """
    _start_limit(limit)
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        return call()
    except Timeout:
        row.status = f"cpu>{limit:g}s"
    except Exception as exc:
        row.status = f"{type(exc).__name__}"
        row.extra["error"] = str(exc)
    finally:
        _stop_limit()
        row.cpu_s, row.wall_s = time.process_time() - c0, time.perf_counter() - w0
    return None


def run_fipy(Ps, group, nz, scheme, ref, *, full=True, time_tol=1e-4, dt_units=None, limit=120):
    S_r = Ps * D_R
    times = run_times(S_r, full)
    resolved = resolve_scheme(scheme, S_r, D_R, nz)
    control = f"tol={time_tol:.0e}" if dt_units is None else f"dt={dt_units:g}/S"
    row = Row(Ps, group, "fipy", resolved, scheme == "auto", nz, control)
    kw = dict(nz=nz, scheme=scheme, time_tol=time_tol, return_stats=True)
    if dt_units is not None:
        kw["dt"] = dt_units / S_r
    result = _timed(row, limit, lambda: solve(S_r, D_R, PHI0, times, **kw))
    if result is None:
        return row
    phi, stats = result
    row.steps, row.sweeps = stats.steps, stats.sweeps
    measure(row, phi.values, times, ref, Ps)
    return row


def run_peer(Ps, group, nz, flux, tol, ref, *, full=True, auto=False, limit=60):
    S_r = Ps * D_R
    times = run_times(S_r, full)
    row = Row(Ps, group, "peer", flux, auto, nz, f"rtol={tol:.0e}")
    result = _timed(row, limit, lambda: peer_solve(S_r, D_R, PHI0, times, nz, flux, tol))
    if result is None:
        return row
    phi, nfev = result
    row.steps = nfev
    measure(row, phi, times, ref, Ps)
    return row


# -------------------------------------------------------------------------- reference


def build_references(peclets, log, ref_nz=REF_NZ, check_nz=REF_CHECK_NZ):
    """phi at t = 0.3 / S_r on ref_nz cells, and checks of its spatial and temporal error."""
    ref, checks = {}, []
    for Ps in peclets:
        times = np.array([0.0, T_TRANSIENT / Ps])
        c0 = time.process_time()
        fine = peer_solve(Ps, D_R, PHI0, times, ref_nz, "central", REF_TOL)[0][1]
        cpu = time.process_time() - c0
        half = peer_solve(Ps, D_R, PHI0, times, check_nz, "central", REF_TOL)[0][1]
        loose = peer_solve(Ps, D_R, PHI0, times, ref_nz, "central", REF_CHECK_TOL)[0][1]
        space = np.abs(cell_means(fine, check_nz) - half)
        # Richardson: a second-order error at nz = 3200 is a third of the 1600-3200 change
        at800 = np.abs(cell_means(fine, 800) - cell_means(half, 800))
        temporal = np.abs(fine - loose)
        ref[Ps] = fine
        checks.append((Ps, cpu, space.max(), space.mean(), at800.max(), at800.mean(),
                       temporal.max(), fine.min(), fine.max()))
        log(f"  reference P_s = {Ps:g}: {cpu:.1f} s CPU; |nz {ref_nz} - nz {check_nz}| max {space.max():.1e}"
            f" L1 {space.mean():.1e} (on 800 cells: max {at800.max():.1e} L1 {at800.mean():.1e});"
            f" |rtol 1e-10 - 1e-8| max {temporal.max():.1e}; phi in [{fine.min():.2g}, {fine.max():.6g}]")
    return ref, checks


# ------------------------------------------------------------------------------ plan


def plan(quick: bool, limit: float, probe_limit: float):
    """The runs, as (kind, Ps, group, kwargs) in order.

    ``limit``: CPU seconds allowed to one run of groups A and C; ``probe_limit``: to the
    group B runs of schemes that are not the default there (they may crawl or give up).
    """
    runs = []
    nzs = (50, 200) if quick else (50, 100, 200, 400, 800)
    peer_tols = (1e-4, 1e-7) if quick else (1e-4, 1e-6, 1e-8)
    for Ps in PECLETS:
        big = Ps >= 1000
        for nz in nzs:  # A: resolution, scheme auto
            if quick and big and nz != 200:
                continue
            runs.append(("fipy", Ps, "A", dict(nz=nz, scheme="auto", limit=limit)))
            flux = resolve_scheme("auto", Ps, D_R, nz)
            for tol in peer_tols:
                runs.append(("peer", Ps, "A", dict(nz=nz, flux=flux, tol=tol, auto=True)))
        if not quick:  # B: the other schemes at nz = 200
            auto200 = resolve_scheme("auto", Ps, D_R, 200)
            for scheme in ("central", "upwind", "exponential", "powerlaw"):
                if scheme != auto200:
                    runs.append(("fipy", Ps, "B", dict(nz=200, scheme=scheme, limit=probe_limit)))
            other_flux = "upwind" if auto200 == "central" else "central"
            for tol in peer_tols:
                runs.append(("peer", Ps, "B", dict(nz=200, flux=other_flux, tol=tol)))
            if Ps / 100 > 2:  # cell Peclet > 2 at nz = 100: where do the fitted schemes hold?
                for nz in (100, 400, 800):
                    runs.append(("fipy", Ps, "B", dict(nz=nz, scheme="exponential", limit=probe_limit)))
        # C: time control at nz = 200, transient only
        controls = [dict(time_tol=1e-3), dict(time_tol=1e-4), dict(time_tol=1e-5),
                    dict(dt_units=0.03), dict(dt_units=0.01), dict(dt_units=0.003)]
        if quick:
            controls = [dict(time_tol=1e-3), dict(dt_units=0.01)]
        for c in controls:
            runs.append(("fipy", Ps, "C", dict(nz=200, scheme="auto", full=False, limit=limit, **c)))
        for tol in peer_tols:
            flux = resolve_scheme("auto", Ps, D_R, 200)
            runs.append(("peer", Ps, "C", dict(nz=200, flux=flux, tol=tol, auto=True, full=False)))
    return runs


def plan_extra(limit: float):
    """Group D (``--groups D``): follow-up runs the defaults discussion needs, measured
    against a finer reference (nz = 9600, checked against 4800).

    - full runs at nz = 200, scheme auto, time_tol 3e-5 and 1e-5 (P_s = 1, 7.35, 100);
    - P_s = 1000 with the grid resolving the front: nz = 500 (cell Peclet 2, the last nz
      where ``auto`` takes central), 1600, 2400; the peer at the same nz, and the peer's
      central flux at nz = 400 (cell Peclet 2.5) to see where central stops being bounded.
    """
    runs = []
    for Ps in PECLETS[:3]:
        flux = resolve_scheme("auto", Ps, D_R, 200)
        for tol in (3e-5, 1e-5):
            runs.append(("fipy", Ps, "D", dict(nz=200, scheme="auto", time_tol=tol, limit=limit)))
        runs.append(("peer", Ps, "D", dict(nz=200, flux=flux, tol=1e-6, auto=True)))
    Ps = 1000.0
    for nz in (500, 1600, 2400):
        runs.append(("fipy", Ps, "D", dict(nz=nz, scheme="auto", limit=limit)))
        for tol in (1e-4, 1e-6):
            runs.append(("peer", Ps, "D", dict(nz=nz, flux="central", tol=tol, auto=True)))
    for nz, flux in ((400, "central"), (500, "upwind")):
        runs.append(("peer", Ps, "D", dict(nz=nz, flux=flux, tol=1e-6)))
    return runs


# ---------------------------------------------------------------------------- output


COLUMNS = [
    ("Ps", "{:g}", 5), ("grp", "{}", 3), ("solver", "{}", 5), ("scheme", "{}", 12),
    ("nz", "{:d}", 4), ("control", "{}", 10), ("steps", "{:d}", 6), ("sweeps", "{:d}", 6),
    ("cpu_s", "{:.2f}", 6), ("wall_s", "{:.2f}", 6), ("tr_max", "{:.1e}", 7),
    ("tr_L1", "{:.1e}", 7), ("ss_max", "{:.1e}", 7), ("ss_L1", "{:.1e}", 7),
    ("ss_maxpt", "{:.1e}", 8), ("drift", "{:.0e}", 6), ("over", "{:.0e}", 6),
    ("mass", "{:.0e}", 6), ("status", "{}", 6),
]


def _cell(row: Row, name, fmt):
    if name == "grp":
        return row.group
    if name == "scheme":
        return row.scheme + ("*" if row.auto else "")
    value = getattr(row, name)
    if isinstance(value, float) and not np.isfinite(value):
        return "-"
    if name in ("steps", "sweeps") and (value == 0 or row.solver == "peer" and name == "sweeps"):
        return "-"
    return fmt.format(value)


def format_table(rows):
    head = " ".join(f"{n:>{w}}" for n, _, w in COLUMNS)
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(" ".join(f"{_cell(r, n, f):>{w}}" for n, f, w in COLUMNS))
    return "\n".join(lines)


def matched_ratios(rows):
    """FiPy CPU time over the cheapest peer run of the same P_s, nz, flux and group that is
    at least as accurate (transient L1 and, for full runs, steady max within 10 %)."""
    out = []
    for f in rows:
        if f.solver != "fipy" or f.status != "ok" or f.scheme not in ("central", "upwind"):
            continue
        if f.group == "C" and f.control != "tol=1e-04":
            continue
        peers = [p for p in rows if p.solver == "peer" and p.status == "ok" and p.Ps == f.Ps
                 and p.nz == f.nz and p.scheme == f.scheme and p.group == f.group]

        def good(p):
            ok = p.tr_L1 <= 1.1 * f.tr_L1 + 1e-12
            if np.isfinite(f.ss_max):
                ok = ok and p.ss_max <= 1.1 * f.ss_max + 1e-12
            return ok

        match = [p for p in peers if good(p)]
        if not match:
            continue
        p = min(match, key=lambda p: p.cpu_s)
        out.append((f, p, f.cpu_s / p.cpu_s, f.wall_s / p.wall_s))
    return out


def format_ratios(ratios):
    lines = [f"{'Ps':>5} {'grp':>3} {'scheme':>8} {'nz':>4} {'fipy cpu':>9} {'peer':>10} "
             f"{'peer cpu':>9} {'cpu ratio':>9} {'wall ratio':>10} {'|ss fipy - ss peer|':>20}"]
    for f, p, rc, rw in ratios:
        same = abs(f.ss_max - p.ss_max) if np.isfinite(f.ss_max) else np.nan
        lines.append(f"{f.Ps:>5g} {f.group:>3} {f.scheme:>8} {f.nz:>4d} {f.cpu_s:>9.2f} "
                     f"{p.control:>10} {p.cpu_s:>9.3f} {rc:>9.0f} {rw:>10.0f} {same:>20.1e}")
    if ratios:
        rc = np.array([r[2] for r in ratios])
        lines.append(f"FiPy/peer CPU-time ratio at matched accuracy: median {np.median(rc):.0f}, "
                     f"range {rc.min():.0f} - {rc.max():.0f} ({len(rc)} pairs)")
    return "\n".join(lines)


TARGETS = (("max", "tr_max", "ss_max", 2e-3), ("L1", "tr_L1", "ss_L1", 1e-3))


def cheapest_meeting(rows):
    """Per P_s, target and solver: the cheapest full run (groups A, B, D) whose transient and
    steady errors are both within the target."""
    out = []
    for Ps in PECLETS:
        for name, tr, ss, target in TARGETS:
            best = {}
            for solver in ("fipy", "peer"):
                ok = [r for r in rows if r.Ps == Ps and r.solver == solver and r.status == "ok"
                      and r.group in "ABD" and getattr(r, tr) <= target and getattr(r, ss) <= target]
                best[solver] = min(ok, key=lambda r: r.cpu_s) if ok else None
            out.append((Ps, name, target, best["fipy"], best["peer"]))
    return out


def format_cheapest(cheapest):
    def desc(r):
        return "none" if r is None else f"{r.scheme} nz={r.nz} {r.control} {r.cpu_s:.2f}s"
    lines = [f"{'Ps':>5} {'target':>13} {'cheapest FiPy run':>34} {'cheapest peer run':>34} {'ratio':>6}"]
    for Ps, name, target, f, p in cheapest:
        ratio = f"{f.cpu_s / p.cpu_s:.0f}" if f is not None and p is not None else "-"
        label = f"{name} <= {target:.0e}"
        lines.append(f"{Ps:>5g} {label:>13} {desc(f):>34} {desc(p):>34} {ratio:>6}")
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(PECLETS), figsize=(4.2 * len(PECLETS), 7.5), squeeze=False)
    styles = {"central": ("tab:blue", "o"), "upwind": ("tab:red", "s"),
              "exponential": ("tab:green", "^"), "powerlaw": ("tab:olive", "v")}
    for j, Ps in enumerate(PECLETS):
        for i, (err, label) in enumerate((("tr_L1", f"transient L1 error (t = {T_TRANSIENT}/S_r)"),
                                          ("ss_max", "steady max error vs eq. (7)"))):
            ax = axes[i, j]
            for r in rows:
                if r.Ps != Ps or r.status != "ok":
                    continue
                y = getattr(r, err)
                if not np.isfinite(y) or y <= 0:
                    continue
                color, marker = styles.get(r.scheme, ("k", "x"))
                face = color if r.solver == "fipy" else "none"
                size = 4 + 2 * np.log2(r.nz / 50)
                ax.loglog(r.wall_s, y, marker=marker, ms=size, mfc=face, mec=color, ls="none",
                          alpha=0.5 if r.group == "C" else 0.9)
            series = {}
            for r in rows:
                if r.Ps == Ps and r.group == "A" and r.status == "ok" and np.isfinite(getattr(r, err)):
                    series.setdefault((r.solver, r.control), []).append(r)
            for (solver, control), rs in series.items():
                rs.sort(key=lambda r: r.nz)
                ax.loglog([r.wall_s for r in rs], [getattr(r, err) for r in rs], color="0.6",
                          lw=0.8, ls="-" if solver == "fipy" else ":", zorder=0)
            ax.axhline(2e-3, color="0.4", lw=0.6, ls="--")
            ax.set_title(f"P_s = {Ps:g}")
            ax.set_xlabel("wall time (s)")
            if j == 0:
                ax.set_ylabel(label)
            ax.grid(True, which="both", alpha=0.3)
    handles = [plt.Line2D([], [], color=c, marker=m, ls="none", label=s) for s, (c, m) in styles.items()]
    handles += [plt.Line2D([], [], color="k", marker="o", ls="none", label="FiPy (filled)"),
                plt.Line2D([], [], color="k", marker="o", mfc="none", ls="none",
                           label="solve_ivp peer (open)")]
    fig.legend(handles=handles, loc="upper center", ncol=6, frameon=False)
    fig.text(0.5, 0.005, "marker size grows with nz (50 ... 800); lines join group A (scheme auto) "
             "by nz, FiPy solid, peer dotted per rtol; faint: group C (to 0.3/S_r only); "
             "dashed: 2e-3", 
             ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _git_state():
    import subprocess

    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "continuum"],
                               capture_output=True, text=True, check=True).stdout.strip()
        return f"git {head}" + (" (continuum/ modified)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "git unknown"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a smaller grid, about 1 CPU minute")
    parser.add_argument("--groups", default="ABC",
                        help="which groups to run: any of A, B, C (the default set) and D "
                             "(follow-up runs on a finer reference; about 4 CPU minutes)")
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default: %(default)s)")
    parser.add_argument("--limit", type=float, default=90.0,
                        help="CPU seconds allowed to one run (default %(default)s)")
    parser.add_argument("--probe-limit", type=float, default=30.0,
                        help="CPU seconds allowed to a run of a non-default scheme in group B "
                             "(default %(default)s)")
    args = parser.parse_args(argv)
    if not args.groups or not set(args.groups.upper()) <= set("ABCD"):
        parser.error(f"--groups {args.groups!r}: letters from A, B, C, D")
    args.out.mkdir(parents=True, exist_ok=True)

    def log(msg):
        print(msg, flush=True)

    start = time.perf_counter()
    log(f"continuum trade: P_s in {PECLETS}, D_r = {D_R:g}, phi0 = {PHI0}, "
        f"{'quick' if args.quick else 'default'} mode; {_git_state()}; "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    log("t_end (steady): " + ", ".join(f"P_s={Ps:g}: {t_end(Ps):.3g} = {t_end(Ps) * Ps:.1f}/S_r"
                                       for Ps in PECLETS))
    # warm-up: imports and first-call costs stay out of the timings
    solve(7.35, 1.0, 0.5, [0.0, 0.01], nz=20)
    peer_solve(7.35, 1.0, 0.5, np.array([0.0, 0.01]), 20, "central", 1e-6)

    groups = set(args.groups.upper())
    refs, checks = {}, []
    runs = [r for r in plan(args.quick, args.limit, args.probe_limit) if r[2] in groups]
    if runs:
        log(f"building references (solve_ivp, central flux, nz = {REF_NZ}, rtol = atol = 1e-10):")
        refs["std"], checks = build_references(PECLETS, log)
    if "D" in groups:
        log("building references for group D (nz = 9600, checked against 4800):")
        refs["fine"], more = build_references(PECLETS, log, 9600, 4800)
        checks += more
        runs += plan_extra(args.limit)
    rows = []
    log(f"{len(runs)} runs")
    for k, (kind, Ps, group, kw) in enumerate(runs, 1):
        ref = refs["fine" if group == "D" else "std"]
        if kind == "fipy":
            row = run_fipy(Ps, group, ref=ref, **kw)
        else:
            row = run_peer(Ps, group, ref=ref, limit=args.limit, **kw)
        rows.append(row)
        log(f"[{k:3d}/{len(runs)} {time.perf_counter() - start:6.0f} s] "
            + " ".join(f"{_cell(row, n, f)}" for n, f, _ in COLUMNS))

    if not rows:
        log("no runs")
        return rows, [], checks
    table = format_table(rows)
    ratios = matched_ratios(rows)
    log(f"\nTable (errors: tr_* at t = 0.3/S_r vs the nz = {REF_NZ} reference (group D: 9600) "
        "as cell means; ss_* at "
        "t_end vs eq. (7): cell means, ss_maxpt at cell centres; * = what scheme 'auto' chose; "
        "peer 'steps' = RHS evaluations)\n")
    log(table)
    log("\nMatched accuracy, FiPy against the cheapest at-least-as-accurate peer run:\n")
    log(format_ratios(ratios))
    cheapest = cheapest_meeting(rows)
    log("\nCheapest full run (A, B, D) whose transient and steady errors both meet a target "
        "(ratio: FiPy CPU / peer CPU):\n")
    log(format_cheapest(cheapest))

    stem = "continuum_trade" + ("" if groups == set("ABC") else "_" + "".join(sorted(groups)))
    with open(args.out / f"{stem}.csv", "w", newline="") as fh:
        names = [k for k in asdict(rows[0]) if k != "extra"] + ["error"]
        writer = csv.DictWriter(fh, fieldnames=names)
        writer.writeheader()
        for r in rows:
            d = {k: v for k, v in asdict(r).items() if k != "extra"}
            d["error"] = r.extra.get("error", "")
            writer.writerow(d)
    plot(rows, args.out / f"{stem}.png")
    log(f"\nwrote {args.out / (stem + '.csv')} and {args.out / (stem + '.png')}; "
        f"total {time.perf_counter() - start:.0f} s wall, {time.process_time():.0f} s CPU")
    return rows, ratios, checks


if __name__ == "__main__":
    main()

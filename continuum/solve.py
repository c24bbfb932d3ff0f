"""The time-dependent segregation-remixing equation (6) in 1D, solved with FiPy.

    d(phi)/dt - d/dzhat( S_r phi (1 - phi) ) = d/dzhat( D_r d(phi)/dzhat ),   zhat in [0, 1],

with no flux of small particles through zhat = 0 and zhat = 1 (Gray & Chugunov 2006; eq. 6
of Thornton et al. 2012 without bulk velocity, as in a periodic box).

Discretisation
--------------
Finite volumes on ``nz`` equal cells (FiPy ``Grid1D``), backward Euler in time, and
Picard sweeps for the nonlinear segregation flux: within a step the flux is written as a
convection of phi with a face velocity w = -S_r (1 - phi*) that is rebuilt from the latest
iterate phi* before every sweep, and sweeps continue until the iterate stops changing.
The converged step therefore solves the fully implicit nonlinear scheme.

The equation is built once; before every sweep its face coefficients are set from the
latest iterate with ``setValue``. FiPy issue #1223 (fixed upstream after the 4.0.3 used
here) is a cached Peclet-dependent stencil that ignores coefficient changes: a test checks
every step against an independently assembled nonlinear scheme, so a stale coefficient
cannot pass unnoticed.

Schemes for the face flux of S_r phi (1 - phi) (``scheme``):

``central``
    -S_r phibar (1 - phibar), phibar the mean of the two cells. Second order. Together with
    the diffusion flux it is monotone (hence bounded in [0, 1]) while the cell Peclet number
    S_r dz / D_r <= 2.
``upwind``
    -S_r phi_above (1 - phi_below): the (1 - phi) factor from the cell below the face and phi
    from the cell above (small particles fall, so "above" is upwind). A monotone flux for any
    cell Peclet number, D_r = 0 included: no face can push phi above 1 or below 0. First
    order.
``exponential``, ``powerlaw``
    FiPy's exponentially fitted schemes with w = -S_r (1 - phi_face). Accurate, but not
    guaranteed to stay in [0, 1] at large cell Peclet numbers.
``auto`` (default)
    ``central`` where the cell Peclet number is <= 2 and ``upwind`` above: bounded always,
    second order wherever the grid resolves the boundary layer (see docs/continuum.md for
    the measured trade that chose it).

Time step: with ``dt=None`` the step is chosen for accuracy. The local error of backward
Euler, about dt^2/2 |phi_tt|, is estimated from the change over the last two steps and
kept near ``time_tol`` (L1 norm over zhat); a step whose sweeps do not converge, or whose
converged state leaves [0, 1] by more than 1e-9, is rejected and retried with a quarter of
the step. Output times are hit exactly. The global error goes as sqrt(time_tol): the
default 3e-5 keeps the transient within 1e-3 of a converged solution at P_s = 7.35
(measured, docs/continuum.md).

``backend="scipy"`` integrates the same cells and fluxes by the method of lines
(``continuum.mol``: BDF from ``scipy.integrate.solve_ivp``, rtol = atol = ``time_tol``):
hundreds of times faster and more accurate in time, bounded only to its tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from continuum._validate import (
    check_fraction,
    check_int_at_least,
    check_nonnegative,
    check_positive,
    check_times,
)

SCHEMES = ("auto", "central", "upwind", "exponential", "powerlaw")
BACKENDS = ("fipy", "scipy")
MIN_CELLS = 4
_BOUND_SLACK = 1e-9  # a converged state outside [-slack, 1 + slack] means dt was too large


@dataclass
class SolverStats:
    """What the solve cost: accepted and rejected steps and linear solves (sweeps) in FiPy;
    right-hand-side evaluations with the SciPy backend."""

    steps: int = 0
    rejected: int = 0
    sweeps: int = 0
    rhs_calls: int = 0


def cell_centres(nz: int) -> np.ndarray:
    """Cell centres of the uniform grid on [0, 1] that ``solve`` uses."""
    return (np.arange(nz) + 0.5) / nz


def initial_profile(phi_initial, nz: int, name: str = "phi_initial") -> np.ndarray:
    """A profile given as a number, an array on the cell centres or a callable of z."""
    z = cell_centres(nz)
    if callable(phi_initial):
        values = np.asarray(phi_initial(z), dtype=float)
        if values.ndim == 0:
            values = np.full(nz, float(values))
        name = f"{name}(z)"
    else:
        values = np.asarray(phi_initial, dtype=float)
        if values.ndim == 0:
            values = np.full(nz, float(values))
    if values.shape != (nz,):
        raise ValueError(
            f"{name} has shape {values.shape}: must be a number or have shape ({nz},), "
            f"one value per cell centre (nz = {nz})"
        )
    return check_fraction(name, values).copy()


def resolve_scheme(scheme: str, S_r: float, D_r: float, nz: int) -> str:
    """The concrete scheme ``auto`` stands for at this cell Peclet number."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme = {scheme!r}: must be one of {', '.join(SCHEMES)}")
    if scheme != "auto":
        return scheme
    if S_r == 0:
        return "central"
    return "central" if D_r > 0 and S_r / (nz * D_r) <= 2.0 else "upwind"


def _warn_if_unresolved(S_r, D_r, nz):
    """Warn when the boundary layer of eq. (7), of width ~1/P_s, is too thin for the grid.

    Measured (docs/continuum.md): the steady max error is ~0.011 (P_s / nz)^2, so a
    2e-3 error needs nz >= 2.35 P_s.
    """
    if S_r > 0 and (D_r == 0 or S_r / D_r > nz / 2.35):
        import warnings

        need = "a front thinner than any grid (D_r = 0)" if D_r == 0 else f"nz >= {int(np.ceil(2.35 * S_r / D_r))}"
        warnings.warn(
            f"nz = {nz} under-resolves P_s = {S_r / D_r if D_r else np.inf:g}: expect steady "
            f"errors above 2e-3 (max norm) near the front; 2e-3 needs {need}",
            stacklevel=3,
        )


class _Stepper:
    """Owns the FiPy mesh, variable and equation; advances phi by one backward-Euler step.

    The equation is built once; before every sweep its face coefficients are set from the
    latest iterate (``setValue``), and tests check the result against an equation rebuilt
    from scratch (FiPy issue #1223). For ``central`` and ``upwind`` each sweep is a Newton
    step of the face flux, written as FiPy convection terms plus an explicit face flux:

    central   F(pb) = -S pb (1 - pb),  pb = face mean:
              F ~ -S (1 - 2 pb*) pb  - S pb*^2
    upwind    G = -S pa (1 - pl),  pa / pl = cell above / below the face:
              G ~ -S (1 - pl*) pa  + S pa* pl  - S pa* pl*

    (the first term of ``upwind`` flows down and so takes pa, the second flows up and takes
    pl). ``exponential`` and ``powerlaw`` use Picard sweeps with w = -S (1 - pb*).
    """

    def __init__(self, S_r, D_r, phi, scheme, max_sweeps, sweep_tol, capacity=None):
        from fipy import (
            CellVariable,
            CentralDifferenceConvectionTerm,
            DiffusionTerm,
            ExponentialConvectionTerm,
            FaceVariable,
            Grid1D,
            LinearLUSolver,
            PowerLawConvectionTerm,
            TransientTerm,
            UpwindConvectionTerm,
        )

        nz = phi.size
        self.S_r, self.D_r, self.scheme = S_r, D_r, scheme
        self.max_sweeps, self.sweep_tol = max_sweeps, sweep_tol
        self.mesh = Grid1D(nx=nz, dx=1.0 / nz)  # faces 1..nz-1 separate cells f-1 (below), f
        self.phi = CellVariable(mesh=self.mesh, value=phi, hasOld=True)
        # LU with an unscaled, tight criterion: FiPy's default relative criterion can return
        # without updating phi when the change is small, which freezes the profile.
        self.solver = LinearLUSolver(criterion="unscaled", tolerance=1e-14, iterations=10)

        def face(): return FaceVariable(mesh=self.mesh, rank=1, value=0.0)

        self.down, self.up, self.explicit = face(), face(), face()
        # capacity: the coefficient of d(phi)/dt, 1 in time; u(z) when marching down a chute
        self.capacity = np.ones(nz) if capacity is None else np.asarray(capacity, dtype=float)
        coeff = 1.0 if capacity is None else CellVariable(mesh=self.mesh, value=self.capacity)
        eq = TransientTerm(coeff=coeff, var=self.phi)
        if S_r > 0:
            if scheme == "upwind":
                eq = eq + UpwindConvectionTerm(coeff=self.down, var=self.phi)
                eq = eq + UpwindConvectionTerm(coeff=self.up, var=self.phi)
            else:
                term = {
                    "central": CentralDifferenceConvectionTerm,
                    "exponential": ExponentialConvectionTerm,
                    "powerlaw": PowerLawConvectionTerm,
                }[scheme]
                eq = eq + term(coeff=self.down, var=self.phi)
            if scheme in ("central", "upwind"):
                eq = eq + self.explicit.divergence
        self.equation = eq == DiffusionTerm(coeff=D_r, var=self.phi) if D_r > 0 else eq

    def set_coefficients(self, phi):
        """Face coefficients linearised about the iterate phi (0 on the walls: no flux)."""
        S, nf = self.S_r, phi.size + 1
        down, up, explicit = np.zeros(nf), np.zeros(nf), np.zeros(nf)
        if self.scheme == "upwind":
            below = np.clip(phi[:-1], 0.0, 1.0)  # clipped so each term keeps its direction
            above = np.clip(phi[1:], 0.0, 1.0)
            down[1:-1] = -S * (1.0 - below)
            up[1:-1] = S * above
            explicit[1:-1] = -S * above * below
        else:
            mean = 0.5 * (phi[:-1] + phi[1:])
            if self.scheme == "central":
                down[1:-1] = -S * (1.0 - 2.0 * mean)
                explicit[1:-1] = -S * mean**2
            else:
                down[1:-1] = -S * (1.0 - mean)
        self.down.setValue(down[None, :])
        self.up.setValue(up[None, :])
        self.explicit.setValue(explicit[None, :])

    def step(self, dt):
        """One converged backward-Euler step; returns (new phi, sweeps, ok)."""
        self.phi.updateOld()
        current = np.array(self.phi.value)
        old = current.copy()
        if self.S_r == 0 and self.D_r == 0:
            return current, 0, True
        for sweep in range(1, self.max_sweeps + 1):
            if self.S_r > 0:
                self.set_coefficients(current)
            self.equation.sweep(var=self.phi, dt=dt, solver=self.solver)
            new = np.array(self.phi.value)
            change = np.max(np.abs(new - current))
            current = new
            if not np.all(np.isfinite(new)):
                return current, sweep, False
            if self.S_r == 0 or change <= self.sweep_tol:  # pure diffusion is linear: one solve
                ok = new.min() >= -_BOUND_SLACK and new.max() <= 1 + _BOUND_SLACK
                new, conserved = self._restore_mass(new, old, self.capacity)
                if not conserved:
                    return new, sweep, False
                self.phi.setValue(new)
                return new, sweep, bool(ok)
        return current, self.max_sweeps, False

    @staticmethod
    def _restore_mass(new, old, capacity):
        """Remove the round-off mass defect of the linear solve.

        The fluxes telescope, so the scheme conserves sum(capacity phi) exactly (the mass,
        or down a chute the small-particle flux); the LU solve does
        so only to about eps * cond, which grows with dt D nz^2 (1e-11 seen at 1e8). The
        defect is spread in proportion to phi (1 - phi), which keeps pure cells pure. A
        defect beyond round-off (> 1e-9 per cell) is not hidden: the step is refused.
        """
        defect = capacity @ old - capacity @ new
        if defect == 0.0:
            return new, True
        if abs(defect) > 1e-9 * new.size:
            return new, False
        weight = np.clip(new * (1.0 - new), 0.0, None)
        total = capacity @ weight
        if total == 0.0:
            return new, True
        return new + defect * weight / total, True

    def reject(self, old):
        self.phi.setValue(old)


def check_common(S_r, D_r, nz, max_sweeps, sweep_tol):
    """Validate the arguments ``solve`` and ``solve_chute`` share; returns them converted."""
    return (
        float(check_nonnegative("S_r", S_r)),
        float(check_nonnegative("D_r", D_r)),
        check_int_at_least("nz", nz, MIN_CELLS),
        check_int_at_least("max_sweeps", max_sweeps, 1),
        float(check_positive("sweep_tol", sweep_tol)),
    )


def result_attrs(equation, S_r, D_r, scheme, nz, stats, **extra):
    """The attrs every solution carries: the equation, its parameters and what it cost."""
    return {
        "long_name": "small-particle concentration",
        "equation": equation,
        "S_r": S_r,
        "D_r": D_r,
        "scheme": scheme,
        "nz": nz,
        "steps": stats.steps,
        "rejected_steps": stats.rejected,
        "sweeps": stats.sweeps,
        "rhs_calls": stats.rhs_calls,
        **extra,
    }


def march(stepper, phi0, times, *, dt, time_tol, progress, desc):
    """Advance ``stepper`` from phi0 at times[0] through every output time.

    Backward-Euler steps, fixed (``dt``) or adaptive: the local error of a step is
    estimated as half the change in the solution's increment between two steps, in the
    L1 norm over zhat (so a sharp front that moves one cell counts by its width, not its
    height), and kept near ``time_tol``. Returns (phi at every output time, SolverStats).
    """
    nz = phi0.size
    stats = SolverStats()
    out = np.empty((times.size, nz))
    out[0] = phi0
    dz = 1.0 / nz
    stiff_rate = stepper.S_r / dz + stepper.D_r / dz**2
    first = 0.05 * stepper.capacity.min() / stiff_rate if stiff_rate > 0 else np.inf
    trial = dt if dt is not None else first
    previous_change = None  # (increment, step) of the last accepted step
    phi = phi0
    t = times[0]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=float(times[-1] - times[0]), desc=desc)

    for k in range(1, times.size):
        while t < times[k]:
            remaining = times[k] - t
            last = trial >= remaining * (1 - 1e-12)
            step = remaining if last else trial
            new, sweeps, ok = stepper.step(step)
            stats.sweeps += sweeps
            error = 0.0
            if ok and dt is None and previous_change is not None:
                increment, previous_step = previous_change
                error = 0.5 * np.mean(np.abs((new - phi) - increment * (step / previous_step)))
            if not ok or error > 2 * time_tol:
                stats.rejected += 1
                stepper.reject(phi)
                trial = step * 0.25
                if trial < 1e-14 * max(1.0, abs(times[-1])):
                    raise RuntimeError(
                        f"{desc}: the step fell below {trial:.3g} at {t:.6g} (S_r = "
                        f"{stepper.S_r:g}, D_r = {stepper.D_r:g}, nz = {nz}, scheme = "
                        f"{stepper.scheme}); try more cells or the 'upwind' scheme"
                    )
                continue
            stats.steps += 1
            previous_change = (new - phi, step)
            phi = new
            t = times[k] if last else t + step
            if bar is not None:
                bar.update(step)
            if dt is not None:
                trial = dt
            else:
                factor = 2.0 if error == 0 else min(2.0, max(0.2, 0.9 * np.sqrt(time_tol / error)))
                # a short last step to an output time must not shrink the next one
                trial = max(trial, step * factor) if last else step * factor
        out[k] = phi
    if bar is not None:
        bar.close()
    return out, stats


def solve(
    S_r,
    D_r,
    phi_initial,
    times,
    *,
    nz=200,
    scheme="auto",
    dt=None,
    time_tol=3e-5,
    max_sweeps=30,
    sweep_tol=1e-11,
    progress=False,
    return_stats=False,
    backend="fipy",
):
    """Solve the 1D segregation-remixing equation (6) with no-flux walls.

    Parameters
    ----------
    S_r : float
        Segregation rate, >= 0 (per unit time).
    D_r : float
        Diffusive remixing, >= 0 (per unit time; zhat is dimensionless).
    phi_initial : float, array_like of shape (nz,), or callable
        phi at ``times[0]``: a uniform value, the values at the cell centres
        ``(i + 0.5) / nz``, or a function of z returning them. In [0, 1].
    times : array_like
        Output times, strictly increasing, >= 0; the first is the initial time.
    nz : int
        Number of finite-volume cells on [0, 1] (>= 4).
    scheme : str
        Face flux of the segregation term: ``auto``, ``central``, ``upwind``,
        ``exponential`` or ``powerlaw`` (see the module docstring).
    dt : float, optional
        Fixed time step (capped by the gaps between output times). Default: chosen
        adaptively for accuracy (``time_tol``).
    time_tol : float
        FiPy: target local error of one step, in the L1 norm over zhat (adaptive ``dt``
        only). SciPy: the relative and absolute tolerance of ``solve_ivp``.
    max_sweeps : int
        Sweeps allowed per step; a step that has not converged by then is retried with a
        quarter of its length.
    sweep_tol : float
        A step has converged when a sweep changes phi by less than this (max norm).
    progress : bool
        Show a tqdm bar over simulated time.
    return_stats : bool
        Also return a ``SolverStats``.
    backend : str
        ``fipy`` (finite volumes in FiPy, backward Euler; bounded to round-off) or
        ``scipy`` (the same cells and fluxes by the method of lines, ``continuum.mol``).

    Returns
    -------
    xarray.DataArray
        ``phi`` with dims (``t``, ``z``), coords ``t`` = times and ``z`` = cell centres;
        attrs record S_r, D_r, the scheme used and the solver cost.
    """
    S_r, D_r, nz, max_sweeps, sweep_tol = check_common(S_r, D_r, nz, max_sweeps, sweep_tol)
    times = check_times("times", times)
    phi0 = initial_profile(phi_initial, nz)
    scheme = resolve_scheme(scheme, S_r, D_r, nz)
    if dt is not None:
        dt = float(check_positive("dt", dt))
    time_tol = float(check_positive("time_tol", time_tol))

    if backend not in BACKENDS:
        raise ValueError(f"backend = {backend!r}: must be one of {', '.join(BACKENDS)}")
    _warn_if_unresolved(S_r, D_r, nz)
    if backend == "scipy":
        if scheme not in ("central", "upwind"):
            raise ValueError(f"scheme = {scheme!r}: backend 'scipy' supports 'auto', 'central' or 'upwind'")
        from continuum.mol import integrate

        out, calls = integrate(S_r, D_r, phi0, times, scheme, time_tol)
        stats = SolverStats(rhs_calls=calls)
    else:
        stepper = _Stepper(S_r, D_r, phi0, scheme, max_sweeps, sweep_tol)
        out, stats = march(stepper, phi0, times, dt=dt, time_tol=time_tol, progress=progress,
                           desc="eq. (6)")

    result = xr.DataArray(
        out,
        dims=("t", "z"),
        coords={"t": times, "z": cell_centres(nz)},
        name="phi",
        attrs=result_attrs("Thornton et al. (2012) eq. (6), 1D, no-flux walls", S_r, D_r, scheme,
                           nz, stats, backend=backend),
    )
    result.z.attrs["long_name"] = "scaled height zhat"
    return (result, stats) if return_stats else result

"""The state of one DEM and its stepping: owns the arrays, calls the kernels, raises named errors.

Python unpacks the contact law and box once into a parameter array; :mod:`dem._kernels` does
the work and returns status codes that :meth:`Engine.step` turns into
:class:`dem.TimeStepTooLarge`, :class:`dem.NonFiniteState`, :class:`dem.ParticleLost` (or
grows the neighbour table).
"""

from __future__ import annotations

import math

import numpy as np

from . import _kernels as K
from .errors import ContactTableFull, NonFiniteState, ParticleLost, TimeStepTooLarge

__all__ = ["Engine", "MODEL_CODES"]

MODEL_CODES = {"normal": K.MODEL_NORMAL, "tangential-dissipation": K.MODEL_TDISS, "friction": K.MODEL_FRICTION}

# names of the arrays that make up the state (saved in checkpoints)
STATE_ARRAYS = ("pos", "vel", "omega", "acc", "alpha", "x_ref", "frame", "disp2", "wall_hist", "wall_f",
                "wall_t", "F", "T", "ovr", "ovk", "ids")


def _table_size(m):
    """Slots of the neighbour table for ``m`` listed pairs: room for twice as many. (The first
    guess, 16 a flowing particle, is ~5x the 3.35 the settled paper chute lists; kept, it was
    44% of the engine's memory there: 1783 bytes a particle against 995 fitted.)"""
    return 2 * m + 64


class Engine:
    """Particles, contact law and neighbour lists of one simulation.

    Parameters
    ----------
    positions, velocities, angular_velocities : ndarray (N, 3)
        Flowing particles first, then fixed ones (``n_flow`` flowing).
    diameters : ndarray (N,)
    n_flow : int
    model : str
        "normal", "tangential-dissipation" or "friction".
    k_n, gamma_n, k_t, gamma_t, mu : float
        Contact law (same for every pair, and for the wall).
    dt : float
    box : (L, W)
        Periodic lengths in x and y.
    gravity : (3,)
    wall_z : float or None
    skin, max_overlap : float
    lost_z : float
        A flowing particle below this height is lost.
    renumber_every : int
        Renumber the flowing particles by height at every this many list builds (0: never,
        the default). The rows then change order: ``ids`` holds each row's particle number
        (its index in the arrays given), and the state arrays, ``radius`` and ``diameters``
        are in row order. :meth:`load_state` takes the row order of the state it loads (the
        constructor's arrays are always in particle order).
    """

    def __init__(self, positions, velocities, angular_velocities, diameters, n_flow, *, model, k_n,
                 gamma_n, k_t, gamma_t, mu, dt, box, gravity, wall_z, skin, max_overlap, lost_z,
                 renumber_every=0, prime=True, threads=None):
        self.threads = threads
        self.model = model
        self.model_code = MODEL_CODES[model]
        self.n_flow = int(n_flow)
        self.n_total = len(diameters)
        N = self.n_total
        self.pos = np.array(positions, dtype=np.float64, order="C").reshape(N, 3)
        self.vel = np.zeros((N, 3))
        self.vel[:] = velocities
        self.vel[self.n_flow:] = 0.0
        self.omega = np.zeros((N, 3))
        self.omega[:] = angular_velocities
        self.omega[self.n_flow:] = 0.0
        self._diameters_given = np.array(diameters, dtype=np.float64)   # in particle order
        self.radius = np.zeros(N)
        self.inv_mass = np.zeros(N)
        self.inv_inertia = np.zeros(N)
        self.ids = np.arange(self.n_flow, dtype=np.int64)   # row -> particle number (renumber_every)
        self._set_rows_constants()
        L, W = box
        params = np.zeros(K.N_PARAMS)
        params[K.P_DT] = dt
        params[K.P_KN] = k_n
        params[K.P_GN] = gamma_n
        params[K.P_KT] = k_t
        params[K.P_GT] = gamma_t
        params[K.P_MU] = mu
        params[K.P_L] = L
        params[K.P_W] = W
        params[K.P_GX], params[K.P_GY], params[K.P_GZ] = gravity
        params[K.P_SKIN] = skin
        params[K.P_WALL] = 0.0 if wall_z is None else 1.0
        params[K.P_WALLZ] = 0.0 if wall_z is None else wall_z
        params[K.P_MAXOV] = max_overlap
        params[K.P_LOSTZ] = lost_z
        self.params = params
        self.renumber_every = renumber_every
        nf = self.n_flow
        self.acc = np.zeros((nf, 3))
        self.alpha = np.zeros((nf, 3))
        self.x_ref = np.zeros((nf, 3))
        self.frame = np.zeros(K.N_FRAME)   # the rebuild test's reference frame (_kernels._set_frame)
        self.disp2 = np.zeros(nf)
        self.wall_hist = np.zeros((nf, 3))
        self.wall_f = np.zeros((nf, 3))
        self.F = np.zeros((nf, 3))       # total contact force on each flowing particle
        self.T = np.zeros((nf, 3))       # total contact torque
        self.wall_t = np.zeros((nf, 3))
        self.ovr = np.zeros(nf)
        self.ovk = np.zeros(nf, np.int64)
        self.istate = np.zeros(K.N_ISTATE, np.int64)
        self.info = np.zeros(8)
        self.nl_start = np.zeros(nf + 1, np.int64)
        self.rev_start = np.zeros(nf + 1, np.int64)
        self.scratch_start = np.zeros(nf + 1, np.int64)
        self._alloc(max(64, 16 * nf))   # a first guess, fitted to the first list (_fit_table)
        self._chunks(1)
        if prime:
            self._rebuild(carry=False)
            self._fit_table()
            self._prime()

    def _set_rows_constants(self):
        """radius, inverse mass and inertia of every row from the given diameters and ``ids``."""
        d = self._diameters_given[self.order()]
        nf = self.n_flow
        self.radius[:] = 0.5 * d
        mass = d[:nf] ** 3
        self.inv_mass[:nf] = 1.0 / mass
        self.inv_inertia[:nf] = 10.0 / (mass * d[:nf] ** 2)

    # ------------------------------------------------------------------ table
    def _alloc(self, cap, keep=0):
        """(Re)allocate the neighbour table with room for ``cap`` pairs, keeping ``keep`` entries."""
        fric = self.model_code == K.MODEL_FRICTION
        normal = self.model_code == K.MODEL_NORMAL   # the reverse index and touch: its threaded gather only
        old = {}
        if keep:
            old = {n: getattr(self, n)[:keep].copy() for n in ("nl_j", "hist", "pf", "touch")}
        self.cap = int(cap)
        self.nl_j = np.zeros(cap, np.int64)
        self.rev_pair = np.zeros(cap if normal else 1, np.int64)
        self.scratch_j = np.zeros(cap, np.int64)
        self.hist = np.zeros((cap if fric else 1, 3))
        self.scratch_hist = np.zeros((cap if fric else 1, 3))
        self.pf = np.zeros((cap, 3))
        self.touch = np.zeros(cap if normal else 1, np.bool_)
        for n, a in old.items():
            getattr(self, n)[: len(a)] = a

    def _chunks(self, n):
        """Per-thread force buffers of the threaded Newton-3 path (one chunk of rows per thread)."""
        if getattr(self, "Fb", None) is None or self.Fb.shape[0] != n:
            nf = self.n_flow
            shape = (n, nf, 3) if n > 1 else (1, 1, 3)
            self.Fb = np.zeros(shape)
            self.Tb = np.zeros(shape)
            self.chunk_start = np.zeros(2 * n + 1, np.int64)   # row starts, then each chunk's highest cross row

    def _fit_table(self):
        """Shrink the neighbour table, after the first build, to _table_size of the pairs listed;
        it grows again when a rebuild needs more (_grow). Its size does not change the bytes."""
        m = int(self.nl_start[self.n_flow])
        if self.cap > _table_size(m):
            self._alloc(_table_size(m), keep=m)
            K._build_reverse(self.n_flow, self.nl_start, self.nl_j, self.rev_start, self.rev_pair)

    def _grow(self, needed):
        m = int(self.nl_start[self.n_flow])
        self._alloc(int(needed * 1.3) + 64, keep=m)

    def _rebuild(self, carry=True):
        for _ in range(4):
            st = K.rebuild(self.pos, self.vel, self.radius, self.n_flow, self.n_total, self.params, self.nl_start,
                           self.nl_j, self.hist, self.rev_start, self.rev_pair, self.scratch_start,
                           self.scratch_j, self.scratch_hist, self.x_ref, self.frame,
                           carry and self.model_code == K.MODEL_FRICTION, self.info)
            if st == K.OK:
                self.istate[K.I_NPAIRS] = self.nl_start[self.n_flow]
                self.istate[K.I_SINCE] = 0
                return
            self._grow(self.info[0])
        raise ContactTableFull(f"neighbour table: could not grow to {int(self.info[0])} pairs")

    def _prime(self):
        import numba

        before = numba.get_num_threads()
        numba.set_num_threads(self._threads())
        try:
            self._chunks(self._threads())
            st = K.prime(self.model_code, self._threads() == 1, self.pos, self.vel, self.omega, self.radius,
                         self.inv_mass, self.inv_inertia, self.n_flow, self.params, self.nl_start, self.nl_j,
                         self.hist, self.wall_hist, self.rev_start, self.rev_pair, self.pf,
                         self.touch, self.F, self.T, self.wall_f, self.wall_t, self.ovr, self.ovk, self.acc,
                         self.alpha, self.x_ref, self.frame, self.disp2, self.istate, self.info, self.chunk_start,
                         self.Fb, self.Tb)
        finally:
            numba.set_num_threads(before)
        self._raise(st)

    # ------------------------------------------------------------------ numbering
    @property
    def renumber_every(self) -> int:
        """List builds between renumberings of the flowing particles by height (0: never)."""
        return int(self.params[K.P_RENUM])

    @renumber_every.setter
    def renumber_every(self, n):
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise ValueError(f"renumber_every = {n!r}: must be an integer >= 0 (0: never)")
        self.params[K.P_RENUM] = int(n)

    @property
    def diameters(self) -> np.ndarray:
        """Diameters in row order (a new array; exact: 2 * (d / 2) == d)."""
        return 2.0 * self.radius

    def order(self) -> np.ndarray:
        """Particle number (index in the arrays given to the constructor) of every row (N,)."""
        return np.concatenate([self.ids, np.arange(self.n_flow, self.n_total, dtype=np.int64)])

    def particle(self, row: int) -> int:
        """The particle number of ``row`` (for messages)."""
        return int(self.ids[row]) if 0 <= row < self.n_flow else int(row)

    # ------------------------------------------------------------------ stepping
    @property
    def dt(self) -> float:
        return float(self.params[K.P_DT])

    @property
    def step_count(self) -> int:
        return int(self.istate[K.I_STEP])

    def _threads(self):
        """Threads for this system: as set, else 1 below 1500 flowing particles (launch cost wins)."""
        import numba

        if self.threads is not None:
            return min(int(self.threads), numba.config.NUMBA_NUM_THREADS)
        return 1 if self.n_flow < 1500 else numba.config.NUMBA_NUM_THREADS

    def step(self, n: int = 1) -> None:
        """Advance ``n`` time steps; raise a named error on a fault.

        The same thread count gives the same bytes (every sum has a fixed order); the normal
        model gives the same bytes for any thread count.
        """
        import numba

        before = numba.get_num_threads()
        numba.set_num_threads(self._threads())
        try:
            self._step(n)
        finally:
            numba.set_num_threads(before)

    def _step(self, n):
        self._chunks(self._threads())
        left = int(n)
        while left > 0:
            st, done = K.run_steps(left, self.model_code, self._threads() == 1, self.pos, self.vel, self.omega,
                                   self.radius, self.inv_mass, self.inv_inertia, self.n_flow, self.n_total,
                                   self.params, self.nl_start, self.nl_j, self.hist, self.wall_hist,
                                   self.rev_start, self.rev_pair, self.scratch_start, self.scratch_j,
                                   self.scratch_hist, self.pf, self.touch, self.F, self.T,
                                   self.wall_f, self.wall_t, self.ovr, self.ovk, self.acc, self.alpha,
                                   self.x_ref, self.frame, self.disp2, self.istate, self.info, self.chunk_start,
                                   self.Fb, self.Tb, self.ids)
            left -= done
            if st == K.TABLE_FULL:
                self._grow(self.info[0])
                continue
            self._raise(st)

    def _raise(self, st):
        if st == K.OK:
            return
        info = self.info
        t = self.step_count * self.dt
        kn = self.params[K.P_KN]
        gn = self.params[K.P_GN]
        m_min = float(np.min(self.diameters[: self.n_flow] ** 3)) if self.n_flow else 1.0
        m_red = 0.5 * m_min
        w2 = kn / m_red - (gn / (2 * m_red)) ** 2
        tc = math.pi / math.sqrt(w2) if w2 > 0 else float("inf")
        # what to change: dt when it is coarse for the contact law; otherwise the impact itself
        # (dt already fine: the contacts are too soft for the speeds of this flow)
        coarse = self.dt > tc / 25
        # info holds rows; the messages name particle numbers (self.particle), as the user gave them
        if st == K.OVERLAP:
            row, j = int(info[1]), int(info[2])
            i = self.particle(row)
            partner = "the wall" if j < 0 else f"particle {self.particle(j)}"
            speed = float(np.linalg.norm(self.vel[row]))
            what = (f"the time step dt = {self.dt:.4g} (t_c / {tc / self.dt:.3g}) is too large for k_n = "
                    f"{kn:.5g} (shortest contact t_c = {tc:.4g}); a safe dt is t_c / 50 = {tc / 50:.4g} "
                    "(time.dt_over_tc <= 0.02)" if coarse else
                    f"dt = t_c / {tc / self.dt:.3g} already resolves the contact (t_c = {tc:.4g}), so the "
                    f"contacts are too soft for this impact (particle {i} moves at {speed:.3g} sqrt(g d_s)): "
                    "stiffer contacts (smaller contact.t_c), a slower flow (box.inclination, start), or a "
                    "larger numerics.max_overlap")
            raise TimeStepTooLarge(
                f"at t = {t:.6g} (step {self.step_count}) particle {i} overlaps {partner} by "
                f"{info[3]:.4g} d_s ({info[0]:.3g} of the smaller diameter, limit "
                f"numerics.max_overlap = {self.params[K.P_MAXOV]:g}): {what}")
        if st == K.TOO_FAST:
            worst = float(np.max(self.ovr)) if self.n_flow else 0.0
            what = (f"dt = {self.dt:.4g} (t_c / {tc / self.dt:.3g}) is too large for k_n = {kn:.5g} or the "
                    f"flow too fast; a safe dt is t_c / 50 = {tc / 50:.4g} (time.dt_over_tc <= 0.02), or raise "
                    "numerics.skin" if coarse else
                    f"dt = t_c / {tc / self.dt:.3g} already resolves the contact, so the flow is too fast "
                    f"({info[0] / self.dt:.3g} sqrt(g d_s)): raise numerics.skin, or slow the flow "
                    "(box.inclination, contact.mu)")
            raise TimeStepTooLarge(
                f"at t = {t:.6g} particle {self.particle(int(info[1]))} would move {info[0]:.4g} d_s in one step, more "
                f"than half the skin ({0.5 * self.params[K.P_SKIN]:g}; largest overlap now {worst:.3g} of "
                f"the smaller diameter): {what}")
        if st == K.NONFINITE:
            raise NonFiniteState(
                f"at t = {t:.6g} particle {self.particle(int(info[1]))} has a non-finite position, velocity or force: "
                "the time step is most likely too large (time.dt_over_tc <= 0.02) or the start too dense")
        if st == K.LOST:
            raise ParticleLost(
                f"at t = {t:.6g} particle {self.particle(int(info[1]))} left through the base (z = {info[2]:.4g} below "
                f"{self.params[K.P_LOSTZ]:g}): the base has holes a particle fits through; keep "
                "base.wall = true or use a denser base (base.max_misses)")
        raise RuntimeError(f"DEM kernel returned unknown status {st}")

    # ------------------------------------------------------------------ views
    def wrapped_positions(self) -> np.ndarray:
        L, W = self.params[K.P_L], self.params[K.P_W]
        p = self.pos.copy()
        p[:, 0] -= L * np.floor(p[:, 0] / L)
        p[:, 1] -= W * np.floor(p[:, 1] / W)
        p[:, 0][p[:, 0] >= L] -= L
        p[:, 1][p[:, 1] >= W] -= W
        return p

    def contacts(self):
        """(i, j, force on i from j, r_i - r_j) of the touching pairs, by row (``ids`` gives the
        particle numbers); the wall is j = -1."""
        return K.contact_list(self.pos, self.radius, self.n_flow, self.params, self.nl_start, self.nl_j,
                              self.pf, self.wall_f)

    def pair_history(self):
        """(i, j, delta_t) of every pair in the neighbour list by row (friction model), for tests."""
        m = int(self.nl_start[self.n_flow])
        i = np.repeat(np.arange(self.n_flow), np.diff(self.nl_start))
        return i, self.nl_j[:m].copy(), self.hist[:m].copy() if self.model_code == K.MODEL_FRICTION else np.zeros((m, 3))

    def neighbour_pairs(self):
        """(i, j) rows of the current neighbour list."""
        m = int(self.nl_start[self.n_flow])
        i = np.repeat(np.arange(self.n_flow), np.diff(self.nl_start))
        return i, self.nl_j[:m].copy()

    def memory_bytes(self) -> int:
        total = 0
        for v in vars(self).values():
            if isinstance(v, np.ndarray):
                total += v.nbytes
        return total

    # ------------------------------------------------------------------ checkpoint
    def state_dict(self) -> dict:
        m = int(self.nl_start[self.n_flow])
        d = {n: getattr(self, n) for n in STATE_ARRAYS}
        d.update(istate=self.istate, nl_start=self.nl_start, nl_j=self.nl_j[:m], hist=self.hist[:m] if
                 self.model_code == K.MODEL_FRICTION else self.hist[:0], pf=self.pf[:m],
                 touch=self.touch[:m] if self.model_code == K.MODEL_NORMAL else self.touch[:0])
        return d

    def load_state(self, d: dict) -> None:
        for n in STATE_ARRAYS:
            if n == "frame" and n not in d:   # older checkpoints: the plain test until the next build
                self.frame[:] = 0.0
                continue
            if n == "ids" and n not in d:     # older checkpoints: never renumbered
                self.ids[:] = np.arange(self.n_flow)
                continue
            getattr(self, n)[...] = d[n]
        self._set_rows_constants()
        # checkpoints from before I_DRIFTED hold 4 entries (it is 0 at every call end), from
        # before I_SINCE 5 (0 with a zero frame: the plain test, which does not use it)
        self.istate[:] = 0
        self.istate[: len(d["istate"])] = d["istate"]
        self.nl_start[:] = d["nl_start"]
        m = int(self.nl_start[self.n_flow])
        if not m <= self.cap <= _table_size(m):
            self._alloc(_table_size(m))
        self.nl_j[:m] = d["nl_j"]
        if self.model_code == K.MODEL_FRICTION:
            self.hist[:m] = d["hist"]
        self.pf[:m] = d["pf"]
        if self.model_code == K.MODEL_NORMAL:   # (older checkpoints hold touch, pti, ptj of every model)
            self.touch[:m] = d["touch"]
        K._build_reverse(self.n_flow, self.nl_start, self.nl_j, self.rev_start, self.rev_pair)

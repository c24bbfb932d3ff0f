"""Issue 5 item 5: from the prepared well-mixed start, S_r / D_r of the transient against the
steady P_s of the same run (docs/transient.md).

Three stages, each resumable, one run directory per size ratio (one Numba thread):

    python benchmarks/transient_runs.py prep    --ratio 2.0 --out runs/transient/r2.0
    python benchmarks/transient_runs.py free    --out runs/transient/r2.0 --t-free 900
    python benchmarks/transient_runs.py analyse --out runs/transient/r2.0

``prep``: :func:`dem.prepare.prepare_mixed` on the scene below; writes the checkpoint at the
release, the release snapshot, ``prep.json`` (t_release, steady flag, history, the
centre-of-mass gap and its random-label standard error, overlap percentiles).
``free``: :func:`dem.simulate` from that checkpoint (nothing imposed) to t_release + t_free.
``analyse``: :func:`dem.profiles`; the steady state of the centres of mass after the
release (:func:`compare.steady_state`); the steady P_s (:func:`compare.fit_profiles`, zhat_f,
5 blocks) over its window; the transient fit (:func:`compare.fit_transient`, from
phi_initial = phi0 at t_release) on blocks of ``--block`` consecutive snapshots from the
release to the end, each scaled by its own base and surface; writes ``result.json``.

The scene (:func:`scene_for`): the as-run law (t_c 0.0287, r_c 0.38, mu 0.8), dt = t_c / 25,
25 degrees, phi0 = 0.5, mixed start (the quick preset's base until issue 7 changed it) in a ``--length`` x 5 d_s box (default 20) with ``--n-small`` small
particles (default 540: about 10 d_s deep, half the paper's depth), outputs every 2.
"""

import argparse
import json
import math
import os
import time

import numpy as np


def scene_for(ratio, length, n_small, output_interval, t_c=None, dt_over_tc=None, seed=0):
    """The runs' scene, pinned: the authors' as-run law (t_c 0.0287, r_c 0.38, mu 0.8) at
    dt = t_c / 25, 25 degrees, rough base with wall, mixed start at solid fraction 0.2, phi0 0.5
    (the quick preset's base as it was until 2026-12-12 16:03, when issue 7 changed it)."""
    import dem

    sc = dem.Scene.paper_as_run(
        float(ratio), particles={"size_ratio": float(ratio), "n_small": int(n_small), "phi0": 0.5},
        box={"length": float(length), "width": 5.0, "inclination": 25.0},
        time={"dt_over_tc": 0.04, "t_end": 400.0, "output_interval": float(output_interval),
              "checkpoint_interval": 50.0},
        start={"kind": "mixed", "solid_fraction": 0.2})
    if seed:
        sc = sc.replace(seed=int(seed))
    if t_c is not None:
        sc = sc.replace(contact={"t_c": float(t_c)})
    if dt_over_tc is not None:
        sc = sc.replace(time={"dt_over_tc": float(dt_over_tc)})
    return sc


def release_state(sim):
    """Centre-of-mass gap (large - small) [d_s], its standard error under random labels,
    and the overlap distribution [d_s] of the state."""
    from dem.prepare import overlap_values
    from dem.snapshots import SPECIES_SMALL

    snap = sim.snapshot()
    nf = sim.n_flow
    z = snap.positions[:nf, 2]
    small = snap.species[:nf] == SPECIES_SMALL
    m = snap.diameters[:nf] ** 3
    gap = np.average(z[~small], weights=m[~small]) - np.average(z[small], weights=m[small])
    se = np.std(z) * math.sqrt(1 / small.sum() + 1 / (~small).sum())
    ov = overlap_values(snap, snap.wall_z)
    pos = ov[ov > 0]
    return {"gap": float(gap), "gap_se_random_labels": float(se),
            "overlap_max": float(ov.max()), "overlap_p50_contacts": float(np.percentile(pos, 50)),
            "overlap_p90_contacts": float(np.percentile(pos, 90)),
            "overlap_p99_contacts": float(np.percentile(pos, 99)),
            "n_contacts": int(pos.size), "n_over_1_percent": int(np.sum(ov > 0.01)),
            "n_flow": int(nf)}


def stage_prep(a):
    import dem
    from dem.prepare import prepare_mixed
    from dem.snapshots import snapshot_path, write_snapshot

    sc = scene_for(a.ratio, a.length, a.n_small, a.output_interval, a.t_c, a.dt_over_tc, a.seed)
    os.makedirs(os.path.join(a.out, "snapshots"), exist_ok=True)
    tic = time.perf_counter()
    prep = prepare_mixed(sc, max_time=a.prep_max, threads=1, progress=True, every=a.every,
                         correct_positions=not a.velocity_only, steady_tol=a.steady_tol)
    wall = time.perf_counter() - tic
    sim = prep.simulation
    st = release_state(sim)
    sc.to_toml(os.path.join(a.out, "scene.toml"))
    sim.save_checkpoint(os.path.join(a.out, "checkpoint.h5"))
    k = int(math.floor(sim.time / sc.time.output_interval + 1e-9))
    write_snapshot(snapshot_path(a.out, k), sim.snapshot())
    rec = {"ratio": a.ratio, "length": a.length, "n_small": a.n_small, "t_c": sc.contact.t_c,
           "seed": sc.seed,
           "dt": sc.dt, "every": a.every, "correct_positions": not a.velocity_only,
           "steady_tol": a.steady_tol,
           "t_release": prep.t_release, "steady": prep.steady, "corrections": prep.corrections,
           "wall_s": wall, "steps": sim.step_count, **st,
           "history": {k: v.tolist() for k, v in prep.history.items()}}
    with open(os.path.join(a.out, "prep.json"), "w") as f:
        json.dump(rec, f, indent=1)
    h = prep.history
    gap = h["com_large"] - h["com_small"]
    print(f"released at t = {prep.t_release:.1f} (steady {prep.steady}), {wall:.0f} s wall; gap "
          f"{st['gap']:+.3f} d_s (random labels se {st['gap_se_random_labels']:.3f}); overlaps max "
          f"{st['overlap_max']:.4f}, p99 {st['overlap_p99_contacts']:.4f}; gap history "
          f"{np.round(gap, 3).tolist()}")


def stage_free(a):
    import dem

    with open(os.path.join(a.out, "prep.json")) as f:
        rec = json.load(f)
    sc = dem.Scene.from_toml(os.path.join(a.out, "scene.toml"))
    t_end = rec["t_release"] + a.t_free
    tic = time.perf_counter()
    dem.simulate(sc, a.out, t_end=t_end, progress=False, threads=1)
    print(f"free run to t = {t_end:.1f}: {time.perf_counter() - tic:.0f} s wall")


def stage_analyse(a):
    import dem
    from compare.fit import fit_profiles
    from compare.fit_transient import fit_transient, plot_transient, transient_profiles
    from compare.steady import steady_state
    from dem.profiles import time_average

    with open(os.path.join(a.out, "prep.json")) as f:
        rec = json.load(f)
    t_rel = rec["t_release"]
    ds = dem.profiles(a.out, t_min=t_rel - 1e-9, width=0.5, dz=0.1)
    t = ds.t.values
    print(f"{t.size} snapshots, t = {t[0]:.1f} .. {t[-1]:.1f}")
    gap = ds.com_large.values - ds.com_small.values
    st = steady_state(t, ds, n_blocks=8, min_tail=0.25)
    print(st.reason)
    out = {"ratio": rec["ratio"], "t_release": t_rel, "t_end": float(t[-1]),
           "gap": {"t": (t - t_rel).tolist(), "gap": gap.tolist()},
           "steady": {"steady": bool(st.steady), "t_steady": float(st.t_steady),
                      "reason": st.reason}}
    if st.steady:
        pf = fit_profiles(ds, n_blocks=5)
        f = pf["f"]
        out["steady_P_s"] = {"P_s": f.peclet, "ci95": list(f.ci95), "phi0": f.phi0,
                             "window": list(pf["window"]), "n_blocks_used": pf["n_blocks_used"],
                             "hac_ci95": list(pf["f_hac"].ci95)}
        print(f"steady P_s (zhat_f) = {f.peclet:.3f} [{f.ci95[0]:.3f}, {f.ci95[1]:.3f}] over "
              f"{pf['window']}; hac [{pf['f_hac'].ci95[0]:.3f}, {pf['f_hac'].ci95[1]:.3f}]")
    # the transient: blocks of a.block consecutive snapshots from the release on
    nb = t.size // a.block
    rows = []
    for i in range(nb):
        lo, hi = t[i * a.block], t[(i + 1) * a.block - 1]
        m = time_average(ds, lo, hi).assign_coords(t=float(np.mean(t[i * a.block:(i + 1) * a.block])))
        rows.append(m.expand_dims("t"))
    import xarray as xr

    blk = xr.concat(rows, "t")
    blk.attrs.update(ds.attrs)
    phi = transient_profiles(blk, scaling="f", bounds_smoothing=3)
    phi0 = float(np.mean(phi.phi0.values))
    res, fit = {}, None
    for refuse in (True, False):
        try:
            fit = fit_transient(phi, phi_initial=phi0, t_initial=t_rel, refuse=refuse)
            break
        except ValueError as err:
            res["refused"] = str(err)
            print("refused:", err)
    if fit is None:
        out["transient"] = res
        with open(os.path.join(a.out, "result.json"), "w") as f:
            json.dump(out, f, indent=1, default=float)
        return
    print(fit.summary())
    print(f"residual sd {fit.noise['sigma']:.3g}, change ratio {fit.change_ratio:.2f}, "
          f"{fit.n_solves} solves, {fit.wall_seconds:.1f} s")
    os.makedirs(os.path.join(a.out, "figures"), exist_ok=True)
    import matplotlib.pyplot as plt

    plt.close(plot_transient(fit, os.path.join(a.out, "figures", "fit_transient.png"), n_times=7))
    res.update(fit.to_dict())
    res["phi0"] = phi0
    res["block"] = a.block
    res["refused_by_default"] = "refused" in res
    # residual sd per zhat third, early vs late, for the misfit description
    r = fit.residuals.values
    res["rms_by_third"] = [float(np.sqrt(np.mean(r[:, j * r.shape[1] // 3:(j + 1) * r.shape[1] // 3] ** 2)))
                           for j in range(3)]
    out["transient"] = res
    out.update(diagnostics(ds, phi, fit, phi0, t_rel, st))
    with open(os.path.join(a.out, "result.json"), "w") as f:
        json.dump(out, f, indent=1, default=float)
    print(f"wrote {os.path.join(a.out, 'result.json')}")


def _zcom(z, y):
    """Centre of mass in zhat of the small particles, per profile."""
    from scipy.integrate import trapezoid

    return trapezoid(z * y, z, axis=-1) / trapezoid(y, z, axis=-1)


def diagnostics(ds, phi, fit, phi0, t_rel, st):
    """What the misfit looks like: the small particles' centre of mass in zhat, data and
    model, over time; the fit to the transient part only (before the steady time); the
    free segregation rate of the centre-of-mass gap; the bulk down-slope velocity."""
    from compare.fit_transient import fit_transient

    out = {}
    z = phi.z.values
    tb = phi.t.values - t_rel
    cd, cm = _zcom(z, phi.values), _zcom(z, fit.model.values)
    c0 = float(_zcom(z, np.full(z.size, phi0)))
    out["zcom"] = {"t": tb.tolist(), "data": cd.tolist(), "model": cm.tolist(), "initial": c0}
    fin = float(np.mean(cd[-max(3, cd.size // 4):]))

    def half_time(c):
        k = np.flatnonzero((c0 - c) >= 0.5 * (c0 - fin))
        return float(tb[k[0]]) if k.size else float("nan")

    out["zcom"]["half_time_data"] = half_time(cd)
    out["zcom"]["half_time_model"] = half_time(cm)
    print(f"small-particle centre of mass in zhat: start {c0:.3f}, final {fin:.3f}; half-way at "
          f"t - t_release = {out['zcom']['half_time_data']:.0f} (data), "
          f"{out['zcom']['half_time_model']:.0f} (model)")
    for lo, hi in ((0, 50), (50, 150), (150, 400), (400, 1e9)):
        m = (tb >= lo) & (tb < hi)
        if m.any():
            print(f"  t - t_release in [{lo}, {hi:g}): rms residual {np.sqrt(np.mean((fit.phi.values[m] - fit.model.values[m]) ** 2)):.3f}, "
                  f"mean zcom data - model {np.mean(cd[m] - cm[m]):+.4f}")
    # eq. (6) conserves the zhat-mean of phi; the data's (eq. 10's phi0 per profile) is not
    from compare.fit_transient import _mean

    mz = _mean(z, phi.values)
    out["phi0_series"] = {"t": tb.tolist(), "phi0": mz.tolist()}
    print(f"zhat-mean of phi (eq. 10): first profile {mz[0]:.3f}, first 5 {mz[:5].mean():.3f}, "
          f"last quarter {mz[-max(1, mz.size // 4):].mean():.3f}, all {mz.mean():.3f}")
    try:
        f1 = fit_transient(phi, phi_initial=float(mz[0]), t_initial=t_rel, refuse=False)
        out["transient_from_first_mean"] = {
            "phi_initial": float(mz[0]), "S_r": f1.S_r, "ci95_S_r": list(f1.ci95_S_r),
            "D_r": f1.D_r, "ci95_D_r": list(f1.ci95_D_r), "peclet": f1.peclet,
            "ci95_peclet": list(f1.ci95_peclet), "sigma": f1.noise["sigma"]}
        print(f"from phi_initial = {mz[0]:.3f} (the first profile's mean) instead:\n" + f1.summary()
              + f"\n  residual sd {f1.noise['sigma']:.3g}")
    except ValueError as err:
        print("from the first profile's mean:", err)
    # the transient part alone
    if st.steady:
        early = phi.sel(t=slice(None, st.t_steady))
        if early.sizes["t"] >= 3:
            try:
                refused = None
                try:
                    fe = fit_transient(early, phi_initial=phi0, t_initial=t_rel)
                except ValueError as err:
                    refused = str(err)
                    print("transient part only, refused:", err)
                    fe = fit_transient(early, phi_initial=phi0, t_initial=t_rel, refuse=False)
                out["transient_before_steady"] = {"refused": refused,
                    "t_max": float(st.t_steady - t_rel), "n_profiles": int(early.sizes["t"]),
                    "S_r": fe.S_r, "ci95_S_r": list(fe.ci95_S_r), "D_r": fe.D_r,
                    "ci95_D_r": list(fe.ci95_D_r), "peclet": fe.peclet,
                    "ci95_peclet": list(fe.ci95_peclet), "sigma": fe.noise["sigma"],
                    "change_ratio": fe.change_ratio}
                print(f"transient part only (t - t_release <= {st.t_steady - t_rel:.0f}, "
                      f"{early.sizes['t']} profiles):\n" + fe.summary())
            except ValueError as err:
                out["transient_before_steady"] = {"error": str(err)}
                print("transient part only:", err)
    # free segregation rate and bulk velocity
    t = ds.t.values - t_rel
    gap = ds.com_large.values - ds.com_small.values
    m40 = t <= 40
    out["gap_rate_first_40"] = float(np.polyfit(t[m40], gap[m40], 1)[0])
    u = (ds.momentum_x.sum("z") / ds.density.sum("z")).values
    out["u"] = {"t": t.tolist(), "u": u.tolist()}
    late = t >= (st.t_steady - t_rel if st.steady else 0.75 * t[-1])
    print(f"free gap rate over the first 40: {out['gap_rate_first_40']:+.4f} d_s per unit time; "
          f"bulk u: first 50 {np.mean(u[t < 50]):.3f}, steady window {np.mean(u[late]):.3f}")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=("prep", "free", "analyse"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--ratio", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=0, help="scene seed (base and packing)")
    ap.add_argument("--length", type=float, default=20.0)
    ap.add_argument("--n-small", type=int, default=540)
    ap.add_argument("--output-interval", type=float, default=2.0)
    ap.add_argument("--t-c", type=float, default=None, help="contact time (default: as run)")
    ap.add_argument("--dt-over-tc", type=float, default=None)
    ap.add_argument("--prep-max", type=float, default=300.0)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--steady-tol", type=float, default=0.02,
                    help="prepare_mixed's steady test (tiny: run to --prep-max)")
    ap.add_argument("--velocity-only", action="store_true",
                    help="the first preparation: velocities corrected, positions not")
    ap.add_argument("--t-free", type=float, default=900.0)
    ap.add_argument("--block", type=int, default=5, help="snapshots per transient profile")
    a = ap.parse_args()
    {"prep": stage_prep, "free": stage_free, "analyse": stage_analyse}[a.stage](a)


if __name__ == "__main__":
    main()

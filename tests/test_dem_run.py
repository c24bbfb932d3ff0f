"""Runs of small chutes: they flow, lose nothing, resume bit for bit, and write a readable run directory."""

import dataclasses
import os
import sys

import h5py
import numpy as np
import pytest

import dem
from compare.cli import main as segcal
from dem.snapshots import write_snapshot


def _tiny(**kw):
    return dem.Scene.tiny(n_small=120, t_end=0.4, **kw).replace(
        time={"output_interval": 0.1, "checkpoint_interval": 0.15})


def _h5_equal(a, b):
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert set(fa.keys()) == set(fb.keys())
        for k in fa.keys():
            x, y = fa[k][()], fb[k][()]
            assert x.dtype == y.dtype and x.shape == y.shape, k
            assert x.tobytes() == y.tobytes(), k
        for k in fa.attrs:
            if k != "scene":
                assert np.array_equal(fa.attrs[k], fb.attrs[k]), k


@pytest.mark.parametrize("model", ["normal", "tangential-dissipation", "friction"])
def test_small_chute_flows_downslope_and_keeps_every_particle(model):
    scene = dem.Scene.tiny(n_small=150, model=model)
    sim = dem.Simulation(scene)
    n = sim.n_flow
    sim.step(int(round(3.0 / sim.dt)))
    v = sim.velocities[:n]
    z = sim.positions[:n, 2]
    assert sim.n_flow == n and np.all(np.isfinite(sim.positions))
    assert np.all(z > scene.base.wall_z)
    assert v[:, 0].mean() > 0.5           # flowing down-slope (x)
    assert abs(v[:, 1].mean()) < 0.2 * v[:, 0].mean()
    if model == "normal":
        assert np.all(sim.angular_velocities == 0)
    else:
        assert np.abs(sim.angular_velocities[:n]).max() > 0


@pytest.mark.parametrize("threads", [1, 2])
def test_resume_gives_the_same_bytes_as_an_uninterrupted_run(tmp_path, threads):
    scene = _tiny()
    a, b = tmp_path / "a", tmp_path / "b"
    dem.simulate(scene, a, progress=False, threads=threads)
    first = dem.simulate(scene, b, t_end=0.2, progress=False, threads=threads)   # interrupted ...
    done = first.step_count
    resumed = dem.simulate(scene, b, progress=False, threads=threads)              # ... and resumed
    # each call reports the steps it ran itself (compare.sweep.dem_rate's rate of a resumed run)
    assert first.last_call["steps"] == done and resumed.last_call["steps"] == resumed.step_count - done > 0
    snaps_a = sorted(os.listdir(a / "snapshots"))
    assert snaps_a == sorted(os.listdir(b / "snapshots")) and len(snaps_a) == 5
    for name in snaps_a:
        _h5_equal(a / "snapshots" / name, b / "snapshots" / name)
    _h5_equal(a / "checkpoint.h5", b / "checkpoint.h5")


def test_the_output_interval_does_not_change_the_trajectory(tmp_path):
    # a preset that outputs half as often (depth14-box20, docs/trade.md) has its every other
    # snapshot, the same bytes, and the same end state
    every, half = tmp_path / "every", tmp_path / "half"
    dem.simulate(_tiny(), every, progress=False)
    dem.simulate(_tiny().replace(time={"output_interval": 0.2}), half, progress=False)
    kept, all_ = sorted(os.listdir(half / "snapshots")), sorted(os.listdir(every / "snapshots"))
    assert len(kept) == 3 and len(all_) == 5
    for k, name in enumerate(kept):   # (named by their number in the run)
        _h5_equal(every / "snapshots" / all_[2 * k], half / "snapshots" / name)
    _h5_equal(every / "checkpoint.h5", half / "checkpoint.h5")


def test_every_snapshot_is_fsynced_before_the_checkpoint_after_it(tmp_path, monkeypatch):
    simulate_mod = sys.modules["dem.simulate"]   # (dem.simulate is the function)

    events = []
    fsync = simulate_mod.fsync_paths
    save = dem.Simulation.save_checkpoint
    monkeypatch.setattr(simulate_mod, "fsync_paths", lambda paths: (events.extend(("fsync", p) for p in paths),
                                                                    fsync(paths)))
    monkeypatch.setattr(dem.Simulation, "save_checkpoint", lambda self, path: (events.append(("ckpt", None)),
                                                                               save(self, path)))
    dem.simulate(_tiny(), tmp_path / "run", progress=False)
    written = sorted(str(p) for p in (tmp_path / "run" / "snapshots").iterdir())
    synced = [p for kind, p in events if kind == "fsync"]
    assert sorted(synced) == written and len(written) == 5          # each once
    assert [k for k, _ in events].count("ckpt") == 3                 # t = 0.15, 0.3 and the end
    assert events[-1] == ("ckpt", None)                              # none left unsynced after the last
    for i, (kind, _) in enumerate(events):
        if kind == "ckpt":   # every snapshot written before this checkpoint was synced before it
            before = {p for k, p in events[:i] if k == "fsync"}
            t_ckpt = len([e for e in events[:i] if e[0] == "ckpt"])
            assert len(before) == {0: 2, 1: 4, 2: 5}[t_ckpt]


def test_snapshot_times_are_read_again_when_a_file_changes(tmp_path):
    scene = _tiny().replace(time={"t_end": 0.2})
    dem.simulate(scene, tmp_path / "run", progress=False)
    run = dem.open_run(tmp_path / "run")
    times = run.times.copy()
    np.testing.assert_allclose(times, [0.0, 0.1, 0.2], atol=scene.dt)
    write_snapshot(run.paths[1], dataclasses.replace(run[1], t=0.125))   # rewritten (a new file)
    assert list(dem.open_run(tmp_path / "run").times) == [times[0], 0.125, times[2]]


def test_a_checkpoint_without_the_shear_frame_resumes(tmp_path):
    """Checkpoints from before the shear-frame rebuild test (no ``frame``, a 5-entry istate)
    resume with the plain test until the next list build, then with the fitted frame."""
    sim = dem.Simulation(_tiny())
    sim.step(200)
    sim.save_checkpoint(tmp_path / "ck.h5")
    with h5py.File(tmp_path / "ck.h5", "r+") as f:
        del f["frame"]
        istate = f["istate"][()][:5]
        del f["istate"]
        f.create_dataset("istate", data=istate)
    old = dem.Simulation.from_checkpoint(tmp_path / "ck.h5")
    assert np.all(old.engine.frame == 0.0) and old.step_count == 200
    builds = old.engine.istate[2]
    while old.engine.istate[2] == builds:
        old.step(10)
    assert old.engine.frame[2] != 0.0 and np.all(np.isfinite(old.positions))


@pytest.mark.parametrize("model", ["friction", "normal"])
def test_a_checkpoint_with_the_old_pair_arrays_resumes_to_the_same_bytes(model, tmp_path):
    """Checkpoints from before 2026-12-24 also hold the pair torques ``pti``, ``ptj`` (never
    read) and a contact flag per listed pair for every model (now the normal model's only):
    they resume to the bytes of an uninterrupted run, and new checkpoints no longer hold them."""
    scene = _tiny(model=model)
    sim = dem.Simulation(scene, threads=2)
    sim.step(150)
    sim.save_checkpoint(tmp_path / "ck.h5")
    with h5py.File(tmp_path / "ck.h5", "r+") as f:
        assert "pti" not in f and "ptj" not in f
        m = len(f["nl_j"])
        assert len(f["touch"]) == (m if model == "normal" else 0)
        for name in ("pti", "ptj"):
            f.create_dataset(name, data=np.full((m, 3), 7.0))
        if model != "normal":
            del f["touch"]
            f.create_dataset("touch", data=np.ones(m, np.bool_))
    old = dem.Simulation.from_checkpoint(tmp_path / "ck.h5", threads=2)
    old.step(150)
    sim.step(150)
    for name in ("positions", "velocities", "angular_velocities"):
        assert getattr(old, name).tobytes() == getattr(sim, name).tobytes(), name


@pytest.mark.parametrize("model", ["friction", "normal"])
def test_same_seed_and_thread_count_give_the_same_bytes(model):
    scene = _tiny(model=model)
    runs = {}
    for threads in (1, 2, 1, 2):
        sim = dem.Simulation(scene, threads=threads)
        sim.step(400)
        snap = sim.snapshot()   # in particle order (threaded rotating paths renumber after the drift)
        got = (snap.positions.tobytes(), snap.velocities.tobytes(), snap.angular_velocities.tobytes())
        assert runs.setdefault(threads, got) == got
        last = sim
    one = np.frombuffer(runs[1][0]).reshape(-1, 3)
    two = np.frombuffer(runs[2][0]).reshape(-1, 3)
    if model == "normal":
        assert runs[1] == runs[2]          # stored pair forces, gathered: thread count does not matter
    else:
        np.testing.assert_allclose(one, two, atol=1e-6)   # per-thread sums: only round-off apart
    other = dem.Simulation(scene.replace(seed=1))
    other.step(1)
    assert other.positions.tobytes() != last.positions.tobytes()


def test_run_directory_reader_and_cli(tmp_path, capsys):
    scene = dem.Scene.tiny(n_small=120, t_end=2.0).replace(time={"output_interval": 0.5})
    path = tmp_path / "scene.toml"
    scene.to_toml(path)
    out = tmp_path / "run"
    assert segcal(["run", str(path), "--out", str(out), "--no-progress"]) == 0
    run = dem.open_run(out)
    assert run.scene == scene
    np.testing.assert_allclose(run.times, [0.0, 0.5, 1.0, 1.5, 2.0], atol=scene.dt)
    snap = run.at(2.0)
    n = len(snap.diameters)
    assert snap.positions.shape == (n, 3) and snap.velocities.shape == (n, 3)
    assert snap.small.sum() == scene.particles.n_small and snap.large.sum() == scene.particles.n_large
    assert np.all((snap.positions[:, 0] >= 0) & (snap.positions[:, 0] < scene.box.length))
    # contacts: i flowing, j a particle or the wall (-1)
    assert len(snap.contact_i) > 0 and np.all(~snap.fixed[snap.contact_i])
    assert snap.contact_force.shape == (len(snap.contact_i), 3)
    touching = np.linalg.norm(snap.contact_branch, axis=1)
    j = snap.contact_j
    part = j >= 0
    assert np.all(touching[part] < 0.5 * (snap.diameters[snap.contact_i[part]] + snap.diameters[j[part]]))
    # the export subcommand writes a VTK file ParaView reads
    vtp = tmp_path / "s.vtp"
    assert segcal(["export", str(out), "--t", "1.0", "--out", str(vtp)]) == 0
    text = vtp.read_text()
    assert "<VTKFile" in text and f'NumberOfPoints="{n}"' in text
    assert len(dem.read_snapshots(out, t_min=0.9)) == 3


def test_resume_refuses_a_different_scene(tmp_path):
    scene = _tiny()
    dem.simulate(scene, tmp_path, t_end=0.1, progress=False)
    with pytest.raises(ValueError, match="different scene"):
        dem.simulate(scene.replace(contact={"mu": 0.3}), tmp_path, progress=False)


def test_profile_start_follows_eq7_layer_by_layer():
    from continuum import steady_profile, steady_profile_mean
    from dem.build import _profile_order, steady_fraction

    z = np.linspace(0, 1, 101)
    for peclet in (0.0, 0.5, 7.0, 300.0):
        assert np.allclose(steady_fraction(z, 0.3, peclet), steady_profile(z, 0.3, peclet), atol=1e-12)
    ns, nl, n_layers = 600, 75, 12     # ratio 2, phi0 by volume 0.5
    order = _profile_order(ns, nl, 0.5, 7.0, 1.0, 24.0, n_layers, np.random.default_rng(0))
    assert len(order) == ns + nl
    for k in range(n_layers):
        lo = 1.0 + 2.0 * k
        small = sum(1 for sp, a, _ in order if sp == 0 and abs(a - lo) < 1e-9)
        large = sum(1 for sp, a, _ in order if sp == 1 and abs(a - lo) < 1e-9)
        want = steady_profile_mean(0.5, 7.0, k / n_layers, (k + 1) / n_layers)
        assert abs(small - ns * want / 0.5 / n_layers) <= 1
        assert abs(large - nl * (1 - want) / 0.5 / n_layers) <= 1
    # shuffled: neither species goes in first
    assert {sp for sp, _, _ in order[:50]} == {0, 1}


@pytest.mark.parametrize("kind", ["random", "segregated", "profile"])
def test_other_starts(kind):
    start = {"kind": kind, "peclet": 8.0} if kind == "profile" else {"kind": kind}
    scene = dem.Scene.tiny(n_small=100).replace(start=start)
    parts = dem.build(scene)
    n = parts.n_flow
    z = parts.positions[:n, 2]
    small = parts.species[:n] == 0
    if kind == "segregated":
        assert z[small].max() <= z[~small].min()
    if kind == "profile":   # small particles sit low, but not all below all large ones
        assert np.median(z[small]) < np.median(z[~small]) and z[small].max() > z[~small].min()
    sim = dem.Simulation(scene)
    sim.step(200)
    assert np.all(np.isfinite(sim.positions))


# threaded: the closing passes judge alarms by reductions (_kernels._verdict), each model its own pass
@pytest.mark.parametrize("threads, model", [(1, "friction"), (2, "friction"), (2, "normal")])
def test_faults_are_named_errors(threads, model):
    scene = dem.Scene.tiny(n_small=60).replace(contact={"model": model})
    sim = dem.Simulation(scene, threads=threads)
    sim.positions[0, 2] = -5.0  # below the base and the wall
    with pytest.raises(dem.ParticleLost, match="left through the base"):
        sim.step(1)
    sim = dem.Simulation(scene, threads=threads)
    sim.velocities[3, 0] = np.nan
    with pytest.raises(dem.NonFiniteState, match="particle 3"):
        sim.step(1)
    with pytest.warns(UserWarning, match=r"coarser than t_c / 10"):
        sim = dem.Simulation(scene.replace(time={"dt_over_tc": 0.9}), threads=threads)
    with pytest.raises(dem.TimeStepTooLarge, match=r"safe dt"):
        sim.step(3000)


def test_a_fast_impact_at_a_fine_dt_blames_the_flow_not_dt():
    scene = dem.Scene.tiny(n_small=60)            # dt = t_c / 50 already
    sim = dem.Simulation(scene)
    sim.velocities[0] = (0.0, 0.0, -300.0)
    with pytest.raises(dem.TimeStepTooLarge, match=r"already resolves the contact.*300 sqrt\(g d_s\)") as err:
        sim.step(2000)
    assert "safe dt" not in str(err.value)


def test_a_full_neighbour_table_grows_without_changing_the_result():
    # the engine fits its table to twice the first list's pairs; the table's size never
    # changes the result, whether it has room to spare or must grow at a rebuild
    scene = dem.Scene.tiny(n_small=100)
    a = dem.Simulation(scene)
    b = dem.Simulation(scene)
    m = int(b.engine.nl_start[-1])
    assert m <= b.engine.cap <= 2 * m + 64
    roomy = 20 * m + 64
    a.engine._alloc(roomy, keep=m)   # room to spare: never grows
    b.engine._alloc(m, keep=m)       # no room to spare: the next rebuild must grow it
    a.step(4000)
    b.step(4000)
    assert a.engine.cap == roomy and b.engine.cap > m
    assert a.positions.tobytes() == b.positions.tobytes()


def test_threaded_step_is_the_serial_step_up_to_round_off():
    # the threaded rotating path (chunked Newton-3 with per-chunk buffers, fused closing pass,
    # rebuild after the drift) must integrate the same equations. From a landed, dense slab
    # (chunks then share contacts: the buffers are used) the two differ only by round-off over
    # 2000 steps, which grows but stays far below any physical scale
    scene = dem.Scene.tiny(n_small=200).replace(start={"solid_fraction": 0.38})
    a = dem.Simulation(scene, threads=1)
    a.step(6000)                                  # landed: a few hundred touching pairs
    b = dem.Simulation(scene, threads=2)
    b.engine.load_state(a.engine.state_dict())
    builds = b.engine.istate[2]
    a.step(2000)
    b.step(2000)
    L, W = scene.box.length, scene.box.width
    sa, sb = a.snapshot(), b.snapshot()      # in particle order: the two renumber at other steps
    d = sa.positions - sb.positions
    d[:, 0] -= L * np.round(d[:, 0] / L)
    d[:, 1] -= W * np.round(d[:, 1] / W)
    assert np.abs(d).max() < 1e-9
    assert np.abs(sa.velocities - sb.velocities).max() < 1e-9
    assert b.engine.istate[2] > builds + 5         # the list was rebuilt on the way
    assert b.engine.chunk_start[3] >= 0            # the lower chunk buffered terms for rows above it

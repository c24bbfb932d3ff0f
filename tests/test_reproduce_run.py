"""compare.reproduce end to end on tiny real DEM scenes: run, analyse, Fig. 2 from the run
directories, results.csv/json; an interrupted reproduce finishes the rest without redoing
the finished run, and continues the unfinished one from its checkpoint."""

import json
import os

import numpy as np
import pandas as pd
import pytest

import dem
from compare import reproduce as R
from compare.presets import Preset


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="module")
def tiny_preset():
    base = dem.Scene.tiny(2.0, n_small=40, t_end=0.16,
                          time={"output_interval": 0.01, "checkpoint_interval": 0.04})
    return Preset("tiny", base, ratios=(1.5, 2.0), provisional=True, steady={"n_blocks": 4, "min_tail": 0.5},
                  n_blocks=1, snapshot_ratios=(1.5, 2.0), snapshot_times=(0.16,),
                  render_size=(240, 160))


def _flaky_task(scene, run_dir, threads, *, flag):
    """Simulate; the ratio-2 run stops half-way and raises while ``flag`` does not exist yet."""
    if scene.particles.size_ratio == 2.0 and not os.path.exists(flag):
        open(flag, "w").close()
        dem.simulate(scene, run_dir, t_end=scene.time.t_end / 2, progress=False, threads=threads)
        raise RuntimeError("interrupted")
    return R.run_task(scene, run_dir, threads)  # the default task: simulate, then profiles.nc


def _log(run_dir):
    with open(os.path.join(run_dir, "log.txt")) as f:
        return f.read()


def test_interrupted_reproduce_resumes(tmp_path, tiny_preset, scheduler):
    import functools

    task = functools.partial(_flaky_task, flag=str(tmp_path / "interrupted-once"))
    lines = []
    first = R.reproduce(tiny_preset, tmp_path / "out", task=task, scheduler=scheduler, progress=True,
                        fit_unsteady=True, echo=lines.append)
    a, b = first.runs
    assert a.ok and not b.ok and "interrupted" in b.error
    assert [r["status"] for r in first.rows][1] == "run failed"
    assert any("ratio2.0 FAILED" in s for s in lines)
    assert any("one realisation a ratio" in s for s in lines)   # what its intervals do not say
    # the tables are written even so, one row per ratio, the failure flagged
    table = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(table.size_ratio) == [1.5, 2.0] and table.status[1] == "run failed"
    assert tuple(table.columns[:10]) == R.RESULT_COLUMNS
    assert (tmp_path / "out" / "fig2_snapshots.png").exists()  # rendered from the run directory
    assert first.figures["fig2_snapshots"] == "ok"
    log_a = _log(a.run_dir)

    second = R.reproduce(tiny_preset, tmp_path / "out", task=task, scheduler=scheduler, progress=False,
                         fit_unsteady=True, render=False, echo=lines.append)
    a2, b2 = second.runs
    assert a2.reused and a2.ok and _log(a2.run_dir) == log_a  # not run again
    assert b2.ok and not b2.reused
    log_b = _log(b2.run_dir)
    assert log_b.count("start:") == 1 and "resume at step" in log_b  # continued from its checkpoint
    assert dem.open_run(b2.run_dir).times[-1] == pytest.approx(0.16, abs=1e-3)
    record = json.loads((tmp_path / "out" / "results.json").read_text())
    assert record["preset"] == "tiny" and record["provisional"] is True
    assert [r["scene"]["particles"]["size_ratio"] for r in record["runs"]] == [1.5, 2.0]
    assert dem.Scene.from_dict(record["runs"][1]["scene"]) == tiny_preset.scene(2.0)
    assert {"P_max", "k", "P_max_ci95", "k_ci95", "saturation"} <= set(record)
    # a row is "ok" only when steady; anything else is flagged, never fitted quietly
    for r in second.rows:
        assert (r["status"] == "ok") == bool(r["steady"]) or r["status"] == "analysis failed"
        assert r["status"] in ("ok", "not steady", "not steady, fitted", "arrested", "arrested, fitted",
                               "analysis failed")
    assert all(os.path.exists(os.path.join(r.run_dir, "profiles.nc")) for r in second.runs)
    assert second.figures["fig2_snapshots"].startswith("skipped")


def test_the_worker_coarse_grains_what_it_ran_without_reading_it_back(tmp_path, monkeypatch):
    import xarray as xr

    import dem.snapshots

    scene = dem.Scene.tiny(2.0, n_small=40, t_end=0.1, time={"output_interval": 0.01})
    real = dem.snapshots.read_snapshot
    read = []
    monkeypatch.setattr(dem.snapshots, "read_snapshot", lambda path: read.append(path) or real(path))
    fresh = tmp_path / "fresh"
    R.run_task(scene, fresh, 1)
    assert read == []                                      # kept in memory, none read back
    with xr.open_dataset(fresh / "profiles.nc", engine="h5netcdf") as saved:
        xr.testing.assert_identical(saved.load(), dem.profiles(fresh, recompute=True, save=False))
    assert len(read) == len(dem.open_run(fresh)) == 11     # (the check itself reads them)

    # a resumed run (half of it on disk already) reads its files: the same profiles either way
    resumed = tmp_path / "resumed"
    dem.simulate(scene, resumed, t_end=0.05, progress=False, threads=1)
    read.clear()
    R.run_task(scene, resumed, 1)
    assert len(read) == 11
    with xr.open_dataset(resumed / "profiles.nc", engine="h5netcdf") as saved:
        xr.testing.assert_identical(saved.load(), dem.profiles(resumed, recompute=True, save=False))

    # past the memory limit nothing is kept
    kept = R._Kept(limit=1.0)
    dem.simulate(scene, tmp_path / "limited", progress=False, threads=1, on_snapshot=kept)
    assert kept.whole(tmp_path / "limited") is None


def test_given_snapshots_must_be_the_runs(tmp_path):
    scene = dem.Scene.tiny(2.0, n_small=40, t_end=0.03, time={"output_interval": 0.01})
    kept = R._Kept()
    dem.simulate(scene, tmp_path, progress=False, threads=1, on_snapshot=kept)
    snaps = kept.whole(tmp_path)
    assert len(snaps) == 4 and [s.t for s in snaps] == list(dem.open_run(tmp_path).times)
    with pytest.raises(ValueError, match="snapshots: 3 given"):
        dem.profiles(tmp_path, snapshots=snaps[1:], save=False)


def test_changed_run_lengths_extend_and_reuse_the_runs(tmp_path, tiny_preset, scheduler):
    """A preset's longer run length continues that ratio's run from its checkpoint (same
    directory); a shorter one reuses the run and analyses only its first part, as a run that
    stopped there: the same profiles and row."""
    out = tmp_path / "out"
    kw = dict(scheduler=scheduler, progress=False, fit_unsteady=True, render=False, echo=lambda s: None)
    first = R.reproduce(tiny_preset, out, **kw)
    longer = tiny_preset.replace(t_end_by_ratio={1.5: 0.24})
    second = R.reproduce(longer, out, **kw)
    assert [r.run_dir for r in second.runs] == [r.run_dir for r in first.runs]
    assert not second.runs[0].reused and second.runs[1].reused
    assert "resume at step" in _log(second.runs[0].run_dir)
    assert second.rows[0]["t_end"] == pytest.approx(0.24, abs=tiny_preset.base.dt)
    assert second.rows[1] == first.rows[1]

    third = R.reproduce(tiny_preset.replace(t_end_by_ratio={1.5: 0.08}), out, **kw)
    assert all(r.reused for r in third.runs)
    assert third.rows[0]["t_end"] == pytest.approx(0.08, abs=tiny_preset.base.dt)
    alone = R.reproduce(tiny_preset.replace(ratios=(1.5,), t_end_by_ratio={1.5: 0.08}), tmp_path / "alone", **kw)
    assert not alone.runs[0].reused
    row, fresh = third.rows[0], alone.rows[0]
    for column in ("peclet", "peclet_ci_low", "peclet_ci_high", "phi0", "t_end", "window_start", "base", "surface"):
        assert row[column] == pytest.approx(fresh[column], nan_ok=True), column


def test_t_end_factor_continues_a_finished_reproduce(tmp_path, tiny_preset, scheduler):
    """reproduce(t_end_factor=...) runs every ratio that much longer in the same directories,
    continued from their checkpoints, and records the factor."""
    out = tmp_path / "out"
    one = tiny_preset.replace(ratios=(2.0,))
    kw = dict(scheduler=scheduler, progress=False, fit_unsteady=True, render=False, echo=lambda s: None)
    first = R.reproduce(one, out, **kw)
    longer = R.reproduce(one, out, t_end_factor=1.5, **kw)
    assert longer.runs[0].run_dir == first.runs[0].run_dir and not longer.runs[0].reused
    assert "resume at step" in _log(longer.runs[0].run_dir)
    assert longer.rows[0]["t_end"] == pytest.approx(0.24, abs=one.base.dt)
    assert json.loads((out / "results.json").read_text())["t_end_factor"] == 1.5


def test_realisations_run_each_seed_and_combine_them(tmp_path, tiny_preset, scheduler):
    out = tmp_path / "out"
    rep = R.reproduce(tiny_preset, out, scheduler=scheduler, progress=False, fit_unsteady=True, render=False,
                      realisations=2, echo=lambda s: None)
    assert sorted(rep.analyses) == ["ratio1.5-seed0", "ratio1.5-seed1", "ratio2.0-seed0", "ratio2.0-seed1"]
    seeds = {dem.Scene.from_toml(os.path.join(r.run_dir, "scene.toml")).seed for r in rep.runs}
    assert seeds == {0, 1}
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 4 and sorted(runs.seed) == [0, 0, 1, 1]
    table = pd.read_csv(out / "results.csv")
    assert list(table.size_ratio) == [1.5, 2.0] and list(table.n_runs) == [2, 2]
    for ratio, row in zip((1.5, 2.0), rep.rows):
        each = runs[runs.size_ratio == ratio]
        fitted = each[np.isfinite(each.peclet)]
        if len(fitted):
            assert row["peclet"] == pytest.approx(fitted.peclet.mean(), rel=1e-5)   # (csv: 6 digits)
    record = json.loads((out / "results.json").read_text())
    assert record["realisations"] == 2 and set(record["realisation_scatter"]) == {"peclet", "peclet_dense"}
    assert len(record["run_rows"]) == 4 and len(record["rows"]) == 2


def test_preset_realisations_are_named_by_seed(tiny_preset):
    scenes = tiny_preset.scenes(3)
    assert list(scenes)[:3] == ["ratio1.5-seed0", "ratio1.5-seed1", "ratio1.5-seed2"]
    assert [s.seed for s in scenes.values()] == [0, 1, 2, 0, 1, 2]
    assert tiny_preset.scenes(1) == tiny_preset.scenes()
    with pytest.raises(ValueError, match="realisations"):
        tiny_preset.scenes(0)


def test_extend_carries_the_unsteady_runs_further(tmp_path, tiny_preset, scheduler):
    """--extend: a run that is not steady is continued 1.5x further from its checkpoint (same
    directory) and analysed again; a steady one is left as it is."""
    kw = dict(scheduler=scheduler, progress=False, fit_unsteady=True, render=False, echo=lambda s: None)
    preset = tiny_preset.replace(t_end_by_ratio={1.5: 0.04})   # too short to judge: not steady
    plain = R.reproduce(preset, tmp_path / "plain", **kw)
    longer = [a.run["name"] for a in plain.analyses.values() if R.needs_longer(a.row)]
    assert "ratio1.5" in longer
    rep = R.reproduce(preset, tmp_path / "out", extend=1, **kw)
    record = json.loads((tmp_path / "out" / "results.json").read_text())
    assert sorted(record["extended"]) == sorted(longer)
    dt = preset.base.dt
    for name, a in rep.analyses.items():
        t0 = preset.scenes()[name].time.t_end
        if name in longer:
            assert record["extended"][name] == pytest.approx([t0, 1.5 * t0])
            assert a.row["t_end"] == pytest.approx(1.5 * t0, abs=dt)
            assert "resume at step" in _log(a.run["run_dir"])
            assert dem.Scene.from_dict(a.run["scene"]).time.t_end == pytest.approx(1.5 * t0)
        else:
            assert a.row["t_end"] == pytest.approx(t0, abs=dt)
    # the extension round (one run) keeps the first round's threads: a round of one would get
    # every core, and other bytes than a run made that long at once
    cores = os.cpu_count() or 1
    assert {a.run["value"]["threads"] for a in rep.analyses.values()} == {max(1, cores // min(cores, len(rep.analyses)))}
    with pytest.raises(ValueError, match="extend"):
        R.reproduce(preset, tmp_path / "bad", extend=-1, **kw)


def _logged_task(scene, run_dir, threads, *, log):
    """The default task, each call's (size ratio, t_end) appended to ``log``."""
    with open(log, "a") as f:
        f.write(f"{scene.particles.size_ratio:g} {scene.time.t_end:g}\n")
    return R.run_task(scene, run_dir, threads)


def test_a_run_is_extended_on_its_worker_at_once(tmp_path, tiny_preset, scheduler):
    """The extension follows the run's first part in the same task (one worker, both runs too
    short to judge: each run's calls come together, where a round after every run would give
    1.5, 2.0, 1.5, 2.0), the marker records how far the run went, and a second call reuses
    everything as it stands. Runs made without extensions are carried further in a round."""
    import functools

    kw = dict(scheduler=scheduler, progress=False, fit_unsteady=True, render=False, echo=lambda s: None)
    preset = tiny_preset.replace(t_end_by_ratio={1.5: 0.04, 2.0: 0.04})   # too short to judge: not steady
    log = tmp_path / "calls.txt"
    task = functools.partial(_logged_task, log=str(log))
    lines = []
    rep = R.reproduce(preset, tmp_path / "out", extend=1, task=task, **{**kw, "echo": lines.append})
    calls = log.read_text().split("\n")[:4]
    assert sorted(calls) == ["1.5 0.04", "1.5 0.06", "2 0.04", "2 0.06"]
    assert calls[0].split()[0] == calls[1].split()[0] and calls[2].split()[0] == calls[3].split()[0]
    run = rep.analyses["ratio1.5"].run
    assert run["value"]["t_ends"] == pytest.approx([0.04, 0.06])
    # the DEM's cost, both calls of the run summed, and the host's rate in the report
    value = run["value"]
    assert value["particle_steps"] == value["steps"] * preset.scene(1.5).n_flowing and value["dem_seconds"] > 0
    assert sum("flowing particle-steps/s a run" in s for s in lines) == 1
    timings = json.loads((tmp_path / "out" / "results.json").read_text())["timings"]
    assert timings["dem_particle_steps"] == sum(a.run["value"]["particle_steps"] for a in rep.analyses.values())
    assert timings["dem_seconds"] > 0
    with open(os.path.join(run["run_dir"], "sweep.json")) as f:
        assert json.load(f)["t_end"] == pytest.approx(0.06)
    assert rep.rows[0]["t_end"] == pytest.approx(0.06, abs=preset.base.dt)
    again = R.reproduce(preset, tmp_path / "out", extend=1, task=task, **kw)
    assert all(r.reused for r in again.runs) and len(log.read_text().split()) == 8   # no new call
    from compare.sweep import dem_rate
    assert dem_rate(again.runs) is None   # nothing stepped in this call
    assert again.rows == rep.rows
    # made without extensions, then asked for one: reused, and the unsteady run carried in a round
    R.reproduce(preset, tmp_path / "plain", task=task, **kw)
    later = R.reproduce(preset, tmp_path / "plain", extend=1, task=task, **kw)
    assert sorted(log.read_text().split("\n")[-3:-1]) == ["1.5 0.06", "2 0.06"]
    for a, b in zip(later.rows, rep.rows):
        assert a["status"] == b["status"]
        for column in ("peclet", "t_end", "window_start"):
            assert a[column] == pytest.approx(b[column], nan_ok=True), column


def test_needs_longer():
    row = {"status": "ok", "peclet_halves_z": 0.5}
    assert not R.needs_longer(row)
    assert R.needs_longer({**row, "peclet_halves_z": -3.0})
    assert R.needs_longer({"status": "not steady"}) and R.needs_longer({"status": "not steady, fitted"})
    assert not R.needs_longer({"status": "run failed"}) and not R.needs_longer({"status": "arrested"})
    assert not R.needs_longer({"status": "ok", "peclet_halves_z": float("nan")})
    assert R.needs_longer({**row, "peclet_blocks": 2}) and not R.needs_longer({**row, "peclet_blocks": 3})
    assert not R.needs_longer({**row, "peclet_blocks": float("nan")})   # no blocks (a HAC interval)


def test_progress_counts_a_run_carried_past_its_end(tmp_path, tiny_preset):
    """The bar's total grows with a run its task carries further (from the snapshots while it
    runs, from the marker's end when done), so it does not sit at 100% meanwhile."""
    from compare.sweep import MARKER, scene_key

    scene = tiny_preset.scene(2.0)   # t_end 0.16, outputs every 0.01
    running, done = tmp_path / "a", tmp_path / "b"
    (running / "snapshots").mkdir(parents=True)
    for k in range(25):   # t = 0 ... 0.24
        (running / "snapshots" / f"{k:06d}.h5").touch()
    done.mkdir()
    (done / MARKER).write_text(json.dumps({"key": scene_key(scene), "engine_version": dem.ENGINE_VERSION,
                                           "ok": True, "t_end": 0.24, "name": "b"}))
    t, total, n = R._Progress([(str(running), scene), (str(done), scene)], enabled=False)._state()
    assert t == pytest.approx(0.48) and total == pytest.approx(0.48) and n == 1
    # a bar over them starts full, not past its total (which tqdm cannot format)
    with R._Progress([(str(running), scene), (str(done), scene)], interval=60) as progress:
        assert progress.bar.n == pytest.approx(0.48) and progress.bar.total == pytest.approx(0.48)


def test_progress_starts_from_what_earlier_calls_ran(tmp_path, tiny_preset, monkeypatch):
    """A resumed set's bar starts at the time already run (tqdm's ``initial``), so its rate and
    the time it says is left count only what this call runs."""
    scene = tiny_preset.scene(2.0)
    run = tmp_path / "a"
    (run / "snapshots").mkdir(parents=True)
    for k in range(9):   # t = 0 ... 0.08 of 0.16
        (run / "snapshots" / f"{k:06d}.h5").touch()
    monkeypatch.setattr(R.sys, "stderr", open(os.devnull, "w"))
    with R._Progress([(str(run), scene)], interval=60) as progress:
        assert progress.bar.initial == pytest.approx(0.08) and progress.bar.n == pytest.approx(0.08)
        assert progress.bar.total == pytest.approx(0.16)

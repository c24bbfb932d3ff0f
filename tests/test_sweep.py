"""Sweeps on a Dask LocalCluster: two tiny scenes, one failing, the other finishes; reuse."""

import os

import pytest

import dem
from compare.sweep import MARKER, RunResult, dem_rate, run_sweep, scene_key


@pytest.fixture(scope="module")
def scenes():
    return {"a": dem.Scene.tiny(1.5, n_small=40, t_end=0.02),
            "b": dem.Scene.tiny(2.0, n_small=40, t_end=0.02)}


def test_failed_run_is_reported_while_the_other_finishes(tmp_path, scenes, capsys):
    # b's directory holds a checkpoint without its scene: dem.simulate refuses to resume it
    bad_dir = tmp_path / f"b-{scene_key(scenes['b'])}"
    bad_dir.mkdir()
    (bad_dir / "checkpoint.h5").write_bytes(b"not a checkpoint")

    results = run_sweep(scenes, tmp_path, workers=2)
    a, b = results
    assert [r.name for r in results] == ["a", "b"]
    assert a.ok and not a.reused and a.error is None
    assert a.value["t"] == pytest.approx(0.02, abs=scenes["a"].dt)
    assert a.value["threads"] == max(1, (os.cpu_count() or 1) // 2)  # cores not oversubscribed
    assert os.path.exists(os.path.join(a.run_dir, MARKER))
    assert len(dem.open_run(a.run_dir)) >= 2  # snapshots written
    assert not b.ok and b.value is None and "ValueError" in b.error and b.traceback
    assert "run b failed" in capsys.readouterr().err

    # again: a is reused without a cluster; b (its directory repaired) runs now
    (bad_dir / "checkpoint.h5").unlink()
    again = run_sweep(scenes, tmp_path, workers=1, progress=False)
    assert again[0].reused and again[0].ok and again[0].value == a.value
    assert again[1].ok and not again[1].reused
    # what this call stepped: b alone (a reused), all its steps of all its flowing particles
    n = scenes["b"].n_flowing
    assert again[1].value["particle_steps"] == again[1].value["steps"] * n
    rate, steps, seconds = dem_rate(again)
    assert steps == again[1].value["particle_steps"] and rate == pytest.approx(steps / seconds)


def test_all_reused_starts_no_cluster(tmp_path, scenes, monkeypatch):
    import compare.sweep as sweep

    scene = scenes["a"]
    run_dir = tmp_path / f"a-{scene_key(scene)}"
    run_dir.mkdir()
    sweep._write_marker(str(run_dir), scene, RunResult("a", str(run_dir), True, value={"t": 1.0}))
    monkeypatch.setattr(sweep, "_submit_all", lambda *a, **k: pytest.fail("submitted"))
    (result,) = run_sweep({"a": scene}, tmp_path)
    assert result.reused and result.value == {"t": 1.0}
    assert sweep._finished(str(run_dir), scenes["b"], "b") is None  # another scene's marker does not count
    # a finished run copied under another name is reused under the name asked for
    os.rename(run_dir, tmp_path / f"copy-{scene_key(scene)}")
    (copied,) = run_sweep({"copy": scene}, tmp_path)
    assert copied.reused and copied.name == "copy" and copied.value == {"t": 1.0}


@pytest.mark.parametrize("kwargs, match", [
    ({"scenes": {}}, "scenes"),
    ({"scenes": {"a b": None}}, "dem.Scene"),
    ({"workers": 0}, "workers"),
    ({"threads_per_run": 1.5}, "threads_per_run"),
    ({"task": "simulate"}, "task"),
])
def test_bad_input(tmp_path, scenes, kwargs, match):
    args = {"scenes": scenes, "out_dir": tmp_path}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        run_sweep(**args)


def test_bad_names(tmp_path, scenes):
    with pytest.raises(ValueError, match="letters"):
        run_sweep({"a/b": scenes["a"]}, tmp_path)
    with pytest.raises(ValueError, match="unique"):
        run_sweep([scenes["a"], scenes["a"]], tmp_path)


def _light_task(scene, run_dir, threads):
    if scene.particles.size_ratio > 1.8:
        raise RuntimeError("too large")
    return {"ratio": scene.particles.size_ratio, "threads": threads}


def test_existing_scheduler_and_a_custom_task(tmp_path, scenes):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:
        results = run_sweep(scenes, tmp_path, task=_light_task, scheduler=cluster.scheduler_address,
                            threads_per_run=3, progress=False)
    assert results[0].ok and results[0].value == {"ratio": 1.5, "threads": 3}
    assert not results[1].ok and results[1].error == "RuntimeError: too large"


def test_a_run_of_an_older_engine_is_not_reused(tmp_path, scenes, monkeypatch):
    """The reuse key holds dem.ENGINE_VERSION: new kernels give a new run directory, and a
    marker written by another engine version does not count even in the same directory."""
    import compare.sweep as sweep

    scene = scenes["a"]
    old_key = scene_key(scene)
    assert scene_key(scene, engine_version=dem.ENGINE_VERSION) == old_key
    assert scene_key(scene, engine_version="older") != old_key
    run_dir = tmp_path / f"a-{old_key}"
    run_dir.mkdir()
    sweep._write_marker(str(run_dir), scene, RunResult("a", str(run_dir), True, value={"t": 1.0}))
    assert sweep._finished(str(run_dir), scene) is not None
    monkeypatch.setattr(dem, "ENGINE_VERSION", dem.ENGINE_VERSION + "-changed-kernels")
    assert scene_key(scene) != old_key                      # a new directory for the new engine
    assert sweep._finished(str(run_dir), scene) is None     # the old marker is not reused
    submitted = []
    monkeypatch.setattr(sweep, "_submit_all", lambda todo, *a, **k: submitted.extend(todo) or {
        name: RunResult(name, rd, True, value={"t": 2.0}) for name, rd, _ in todo})
    (result,) = run_sweep({"a": scene}, tmp_path, progress=False)
    assert not result.reused and len(submitted) == 1
    assert submitted[0][1] == str(tmp_path / f"a-{scene_key(scene)}")


def _sleeping_task(scene, run_dir, threads):
    import time

    start = time.time()   # (the workers are processes: wall-clock times compare across them)
    time.sleep(scene.time.t_end * 10)
    return scene.time.t_end, start, time.time()


@pytest.mark.parametrize("n_workers", [1, 2])
def test_each_run_starts_dearest_first_on_the_first_free_worker(tmp_path, n_workers):
    # Five runs: on two workers Dask alone would hand each worker its share at once (a few runs
    # are no queue for its scheduler), and a worker would start its cheaper run while the other
    # still held a dearer one waiting.
    t_ends = (0.01, 0.04, 0.02, 0.03, 0.015)
    scenes = {f"r{k}": dem.Scene.tiny(1.5, n_small=40, t_end=t) for k, t in enumerate(t_ends)}
    results = run_sweep(scenes, tmp_path, task=_sleeping_task, workers=n_workers, progress=False)
    assert [r.value[0] for r in results] == list(t_ends)      # results in input order
    spans = sorted((r.value for r in results), key=lambda s: s[1])
    order = [t for t, _, _ in spans]
    dearest = sorted(t_ends, reverse=True)
    assert set(order[:n_workers]) == set(dearest[:n_workers]) and order[n_workers:] == dearest[n_workers:]
    for t, start, _ in spans:   # never more runs out at once than workers
        assert sum(s <= start + 1e-3 and e > start + 1e-3 for _, s, e in spans) <= n_workers, t
    # each later run started as an earlier one ended, not behind it on a busy worker
    ends = sorted(e for _, _, e in spans)
    for k, (_, start, _) in enumerate(spans[n_workers:]):
        assert start >= ends[k] - 1e-3


def test_the_key_leaves_out_the_end_time(scenes):
    scene = scenes["a"]
    assert scene_key(scene.replace(time={"t_end": 0.5})) == scene_key(scene)
    assert scene_key(scene.replace(seed=1)) != scene_key(scene)
    assert scene_key(scene.replace(time={"output_interval": 0.01})) != scene_key(scene)


def test_a_longer_run_continues_the_shorter_and_a_shorter_one_reuses_it(tmp_path, scenes):
    """A scene asked to go further resumes its run directory from the checkpoint (the same bytes
    as a run made to that end at once); asked for less, the longer run is reused."""
    import numpy as np
    from distributed import LocalCluster

    import compare.sweep as sweep

    short = scenes["a"]
    long = short.replace(time={"t_end": 2 * short.time.t_end})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        def run(scene):
            (r,) = run_sweep({"a": scene}, tmp_path / "sweep", scheduler=cluster.scheduler_address,
                             threads_per_run=1, progress=False)
            return r

        first = run(short)
        assert first.ok and sweep._finished(first.run_dir, long) is None   # not far enough
        second = run(long)
        assert second.ok and not second.reused and second.run_dir == first.run_dir
        assert second.value["t"] == pytest.approx(long.time.t_end, abs=long.dt)
        with open(os.path.join(second.run_dir, "log.txt")) as f:
            log = f.read()
        assert log.count("start:") == 1 and "resume at step" in log
        third = run(short)
        assert third.reused and third.run_dir == first.run_dir and third.value == second.value
    direct = dem.simulate(long, tmp_path / "direct", progress=False, threads=1)
    run_dir = dem.open_run(second.run_dir)
    assert len(run_dir) == len(dem.open_run(tmp_path / "direct"))
    last = run_dir[len(run_dir) - 1]
    np.testing.assert_array_equal(last.positions, direct.snapshot().positions)
    np.testing.assert_array_equal(last.velocities, direct.snapshot().velocities)
    assert dem.Scene.from_toml(os.path.join(second.run_dir, "scene.toml")) == long


def test_simulate_asked_for_less_than_the_run_keeps_its_scene(tmp_path, scenes):
    short = scenes["a"]
    long = short.replace(time={"t_end": 2 * short.time.t_end})
    dem.simulate(long, tmp_path, progress=False, threads=1)
    sim = dem.simulate(short, tmp_path, progress=False, threads=1)
    assert sim.time == pytest.approx(long.time.t_end, abs=long.dt)       # nothing run, nothing undone
    assert dem.Scene.from_toml(os.path.join(tmp_path, "scene.toml")) == long
    with open(os.path.join(tmp_path, "log.txt")) as f:
        assert "already past" in f.read()


def test_a_run_left_alone_keeps_the_sweeps_thread_count(tmp_path, scenes):
    """Threads per run come from the whole sweep (reused runs too), not from what is left, so a
    run resumed alone gets the thread count, and the bytes, of the uninterrupted sweep."""
    import compare.sweep as sweep
    from distributed import LocalCluster

    b = tmp_path / f"b-{scene_key(scenes['b'])}"
    b.mkdir()
    sweep._write_marker(str(b), scenes["b"], RunResult("b", str(b), True, value={"t": 1.0}))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        a, reused = run_sweep(scenes, tmp_path, task=_light_task, scheduler=cluster.scheduler_address,
                              progress=False)
    cores = os.cpu_count() or 1
    assert reused.reused and a.ok and a.value["threads"] == max(1, cores // min(cores, 2))


_first_seen = None   # threading.Event set by on_result when it sees the first run's result


def _waiting_task(scene, run_dir, threads):
    if scene.time.t_end > 0.03:   # the dearest: runs first, ends at once
        return "first"
    return "told" if _first_seen.wait(timeout=60) else "not told"


def test_on_result_hears_of_each_run_while_the_others_go_on(tmp_path, scenes):
    import threading

    import compare.sweep as sweep
    from distributed import LocalCluster

    global _first_seen
    _first_seen = threading.Event()
    todo = {"first": dem.Scene.tiny(1.5, n_small=40, t_end=0.04), "second": dem.Scene.tiny(2.0, n_small=40, t_end=0.02),
            "old": scenes["a"]}
    old_dir = tmp_path / f"old-{scene_key(scenes['a'])}"
    old_dir.mkdir()
    sweep._write_marker(str(old_dir), scenes["a"], RunResult("old", str(old_dir), True, value="reused"))
    heard = []

    def on_result(r):
        heard.append((r.name, r.value, r.reused))
        if r.name == "first":
            _first_seen.set()

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        results = run_sweep(todo, tmp_path, task=_waiting_task, scheduler=cluster.scheduler_address,
                            progress=False, on_result=on_result)
    # "second" ran after on_result had heard of "first": it was called as "first" ended
    assert [r.value for r in results] == ["first", "told", "reused"]
    assert sorted(heard) == [("first", "first", False), ("old", "reused", True), ("second", "told", False)]
    assert heard.index(("first", "first", False)) < heard.index(("second", "told", False))
    # all reused: each heard of once, no cluster
    again = []
    run_sweep(todo, tmp_path, task=_waiting_task, progress=False, on_result=again.append)
    assert sorted(r.name for r in again) == ["first", "old", "second"] and all(r.reused for r in again)


def _worker_config(scene, run_dir, threads):
    import dask

    from compare.sweep import QUIET_DASK

    return {k: dask.config.get(k) for k in QUIET_DASK}


def test_the_local_cluster_runs_without_dask_s_profiler_and_fast_ticks(tmp_path, scenes):
    from compare.sweep import QUIET_DASK

    (result,) = run_sweep({"a": scenes["a"]}, tmp_path, task=_worker_config, workers=1, progress=False)
    assert result.ok and result.value == QUIET_DASK   # set on the worker processes too


def test_a_second_cluster_on_the_machine_takes_a_free_port_quietly(tmp_path, scenes):
    import socket
    import warnings

    held = socket.socket()
    try:
        held.bind(("", 8787))   # Dask's default port taken, as by another sweep
        held.listen()
    except OSError:
        pass                    # taken already
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            (result,) = run_sweep({"a": scenes["a"]}, tmp_path, task=_light_task, workers=1, progress=False)
    finally:
        held.close()
    assert result.ok
    assert not [w for w in caught if "already in use" in str(w.message)]

"""Parameter sweeps of DEM scenes on Dask (``dask.distributed``): one run per worker.

``run_sweep(scenes, out_dir)`` runs every scene into its own run directory
``out_dir/NAME-KEY`` (``KEY`` = :func:`scene_key`, a hash of the scene's TOML but for its end
time and of the DEM engine's version ``dem.ENGINE_VERSION``, so that runs of an older engine
are not reused) on

- a ``LocalCluster`` on this machine by default: ``workers`` processes (default: one per
  core, at most one per scene), each with one Dask thread and ``NUMBA_NUM_THREADS`` set to
  ``cores // workers`` (at least 1) before Numba loads, so that the cores are not
  oversubscribed; or
- an existing cluster, ``scheduler="tcp://host:8786"`` (its workers' environment is theirs;
  ``threads_per_run`` is still passed to ``dem.simulate``, which caps Numba's threads).

Progress is a bar over finished runs. A failed run is reported (name, error) as soon as it
fails, while the others go on; the returned list holds a :class:`RunResult` for every scene,
in input order. A run that finished writes ``sweep.json`` (with its ``t_end``) into its run
directory; running the sweep again reuses it without resubmitting when it went at least as
far as the scene asks, and an unfinished run, or one asked to go further (a later
``time.t_end``: the same directory), resumes from its checkpoint (``dem.simulate``). A run
reused for a shorter ``t_end`` holds more than was asked: the analysis cuts it there
(``compare.reproduce``), which gives the bytes of a run that stopped there.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import statistics
import sys
import time
import traceback
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = ["RunResult", "default_threads", "run_sweep", "scene_key", "simulate_task"]

MARKER = "sweep.json"
_NAME = re.compile(r"^[A-Za-z0-9._+-]+$")


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run of a sweep.

    Attributes
    ----------
    name : str
        The scene's name in the sweep.
    run_dir : str
        Its run directory.
    ok : bool
        Whether the task finished without an exception.
    value : object
        What the task returned (JSON-like; ``simulate_task``: a dict with ``t``, ``steps``,
        ``threads``); None on failure.
    error : str or None
        ``"ExceptionType: message"`` on failure.
    traceback : str or None
        The worker's traceback on failure.
    elapsed : float
        Wall time of the task on its worker [s] (0 when reused).
    reused : bool
        True when a finished run was found and not run again.
    """

    name: str
    run_dir: str
    ok: bool
    value: object = None
    error: str | None = None
    traceback: str | None = None
    elapsed: float = 0.0
    reused: bool = False


def _engine_version():
    import dem

    return str(dem.ENGINE_VERSION)


def scene_key(scene, engine_version=None) -> str:
    """A 12-hex-digit hash of the scene's TOML without ``time.t_end``, and of the DEM engine's version.

    Scenes equal but for their end time share a run directory when run by the same engine: a
    longer run continues a shorter one from its checkpoint, and a shorter one reuses a longer
    (a run to T is the first part of any longer run, byte for byte). A new
    ``dem.ENGINE_VERSION`` (bumped whenever the kernels change trajectories, see
    ``dem/version.py``) gives every scene a new directory, so a run of the older engine is
    neither reused nor resumed. (Before 2026-12-22 the key held t_end: such directories are
    not found, and their runs are made again.)

    Parameters
    ----------
    scene : dem.Scene
    engine_version : str, optional
        Default: ``dem.ENGINE_VERSION``.
    """
    version = _engine_version() if engine_version is None else str(engine_version)
    text = scene.replace(time={"t_end": 0.0}).to_toml_string() + "\n# dem.ENGINE_VERSION = " + version + "\n"
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def simulate_task(scene, run_dir, threads, *, on_snapshot=None):
    """The default task: ``dem.simulate(scene, run_dir)`` without a progress bar
    (``on_snapshot``: as :func:`dem.simulate`'s).

    Returns
    -------
    dict
        ``t`` (time reached), ``steps`` (step count), ``threads`` (Numba threads used), and
        what this call ran: ``particle_steps`` (flowing particles x steps) in ``dem_seconds``
        (wall time of the stepping, the snapshots included; :func:`dem_rate`).
    """
    import numba

    import dem

    sim = dem.simulate(scene, run_dir, progress=False, threads=threads, on_snapshot=on_snapshot)
    return {"t": float(sim.time), "steps": int(sim.step_count), "threads": int(numba.get_num_threads()),
            "particle_steps": int(sim.last_call["steps"]) * int(sim.n_flow),
            "dem_seconds": float(sim.last_call["seconds"])}


def dem_rate(results):
    """How fast the DEM ran on these workers: ``(median particle-steps/s a run, particle-steps,
    seconds)`` over the runs of ``results`` (RunResult) that stepped in this call (not reused;
    :func:`simulate_task`'s ``particle_steps`` and ``dem_seconds``, summed over a run's
    extensions); None when none did. One absolute time says little on shared machines whose
    speed varies 1.5x from one to the next of the same kind (docs/reproduce.md): this rate says
    which host a set's minutes were measured on."""
    rates, steps, seconds = [], 0, 0.0
    for r in results:
        v = r.value if isinstance(r.value, dict) else {}
        n, el = v.get("particle_steps", 0), v.get("dem_seconds", 0.0)
        if r.ok and not r.reused and n > 0 and el > 0:
            rates.append(n / el)
            steps += n
            seconds += el
    if not rates:
        return None
    return float(statistics.median(rates)), steps, seconds


def _execute(task, name, scene, run_dir, threads):
    """Run one task on a worker; never raises: failures come back as a RunResult."""
    t0 = time.perf_counter()
    try:
        os.makedirs(run_dir, exist_ok=True)
        value = task(scene, run_dir, threads)
    except Exception as err:  # noqa: BLE001 - reported to the caller, the sweep goes on
        return RunResult(name, run_dir, False, error=f"{type(err).__name__}: {err}",
                         traceback=traceback.format_exc(), elapsed=time.perf_counter() - t0)
    result = RunResult(name, run_dir, True, value=value, elapsed=time.perf_counter() - t0)
    _write_marker(run_dir, scene, result)
    return result


def _write_marker(run_dir, scene, result):
    # a task that carried the run further says how far in its value's "t_ends" (the last)
    t_ends = result.value.get("t_ends") if isinstance(result.value, dict) else None
    t_end = max(float(scene.time.t_end), float(t_ends[-1])) if t_ends else float(scene.time.t_end)
    record = {"key": scene_key(scene), "engine_version": _engine_version(), "t_end": t_end, **asdict(result)}
    try:
        text = json.dumps(record, indent=1)
    except TypeError:
        record["value"] = repr(result.value)
        text = json.dumps(record, indent=1)
    tmp = os.path.join(run_dir, MARKER + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, os.path.join(run_dir, MARKER))


def default_threads(n_runs, workers=None) -> int:
    """Numba threads per run when none are given: cores // workers, ``workers`` defaulting to
    min(cores, ``n_runs``), at least 1."""
    cores = os.cpu_count() or 1
    return max(1, cores // (int(workers) if workers is not None else min(cores, n_runs)))


def _finished_record(run_dir, scene):
    """The marker (a dict; its ``t_end`` how far the run went) of a finished run of this scene by
    this engine that went at least to the scene's t_end, or None."""
    path = os.path.join(run_dir, MARKER)
    if not os.path.exists(path):
        return None
    try:
        with open(path) as f:
            record = json.load(f)
    except (OSError, ValueError):
        return None
    if (record.get("key") != scene_key(scene) or record.get("engine_version") != _engine_version()
            or not record.get("ok") or not record.get("t_end", -1.0) >= scene.time.t_end - 0.5 * scene.dt):
        return None
    return record


def _finished(run_dir, scene, name=None):
    """The RunResult (named ``name`` when given: a directory copied under another run's name
    keeps the name it was made under in its marker) stored by a finished run of this scene by this
    engine that went at least to the scene's t_end (:func:`_finished_record`), or None."""
    record = _finished_record(run_dir, scene)
    if record is None:
        return None
    return RunResult(record["name"] if name is None else name, run_dir, True, value=record.get("value"),
                     reused=True)


def _named(scenes):
    if hasattr(scenes, "items"):
        items = list(scenes.items())
    else:
        items = [(None, s) for s in scenes]
    if not items:
        raise ValueError("scenes must hold at least one scene, got none")
    named = []
    for name, scene in items:
        if not hasattr(scene, "to_toml_string"):
            raise ValueError(f"scenes[{name!r}] must be a dem.Scene, got {type(scene).__name__}")
        key = scene_key(scene)
        name = key if name is None else str(name)
        if not _NAME.match(name):
            raise ValueError(f"scene name {name!r} must use only letters, digits and . _ + -")
        dirname = key if name == key else f"{name}-{key}"
        named.append((name, dirname, scene))
    names = [n for n, _, _ in named]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"scene names must be unique, got {dup} more than once")
    return named


def _particle_steps(scene):
    """A run's cost: flowing particles x time steps (the order runs are started in)."""
    return scene.n_flowing * scene.time.t_end / scene.dt


#: Dask settings of the LocalCluster a sweep starts: its statistical profiler (every 10 ms),
#: event-loop health tick (every 20 ms), memory and system monitors (100 and 500 ms) took ~8% of
#: a core in the scheduler, nannies and two workers while the runs went on, ~1.2% with these
#: (measured on the 2-core machine, docs/sweep.md): ~3% of a 2-core set's wall time. The runs
#: are minutes long, their memory steady, and no dashboard is shown, so nothing is lost.
QUIET_DASK = {"distributed.worker.profile.enabled": False,
              "distributed.admin.tick.interval": "1s",
              "distributed.worker.memory.monitor-interval": "1s",
              "distributed.admin.system-monitor.interval": "2s"}


def _start_local_cluster(workers, threads):
    import logging

    import dask
    from distributed import Client, LocalCluster

    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)}
    # dashboard_address ":0": the scheduler's HTTP server on a free port (None still takes
    # 8787, and a second sweep on the machine warned that the port was in use)
    with dask.config.set(QUIET_DASK):   # the nannies hand it to their workers
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, env=env,
                               dashboard_address=":0", silence_logs=logging.ERROR)
        client = Client(cluster)
    return client, cluster


def run_sweep(scenes, out_dir, *, task=simulate_task, scheduler=None, workers=None,
              threads_per_run=None, progress=True, reuse=True, on_result=None):
    """Run every scene into ``out_dir/NAME-KEY`` on Dask; failures are reported, not raised.

    Parameters
    ----------
    scenes : Mapping[str, dem.Scene] or Sequence[dem.Scene]
        The runs. Names (letters, digits, ``. _ + -``; unique) label the run directories;
        a sequence is named by :func:`scene_key`.
    out_dir : str or path
        Parent of the run directories (created).
    task : callable, optional
        ``task(scene, run_dir, threads) -> value`` run on a worker (picklable; default
        :func:`simulate_task`). An exception marks that run failed. A task that carries the
        run past the scene's t_end says how far by a dict value with ``t_ends`` (the lengths
        run, the last the furthest): the run's marker then records that end, so a later
        sweep of the longer scene reuses the run.
    scheduler : str, optional
        Address of an existing Dask scheduler; default: start a LocalCluster.
    workers : int, optional
        LocalCluster worker processes, >= 1 (default: min(cores, runs to do)).
    threads_per_run : int, optional
        Numba threads per run, >= 1 (default: cores // workers, at least 1, with ``workers``
        defaulting to min(cores, number of scenes): all the scenes, reused ones too, so a run
        resumed alone keeps the thread count, and the bytes, it had in the whole sweep).
    progress : bool, optional
        Show a bar over finished runs and report failures on stderr (default True).
    reuse : bool, optional
        Skip runs whose directory holds a finished run of the same scene by the same DEM
        engine (``dem.ENGINE_VERSION``; default True).
    on_result : callable, optional
        Called in this process with each :class:`RunResult` as soon as it is known (the
        reused runs once the others are submitted, then each run as it ends, failed ones too),
        while the other runs go on: e.g. to analyse a run while the workers still simulate
        the rest. An exception it raises ends the sweep.

    Returns
    -------
    list of RunResult
        One per scene, in input order (the runs start dearest first: flowing particles x
        steps).
    """
    named = _named(scenes)
    cores = os.cpu_count() or 1
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if threads_per_run is not None and (isinstance(threads_per_run, bool)
                                        or int(threads_per_run) != threads_per_run or threads_per_run < 1):
        raise ValueError(f"threads_per_run must be an integer >= 1, got {threads_per_run!r}")
    if not callable(task):
        raise ValueError(f"task must be callable, got {type(task).__name__}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    results, todo = {}, []
    for name, dirname, scene in named:
        run_dir = str(out_dir / dirname)
        done = _finished(run_dir, scene, name) if reuse else None
        if done is not None:
            results[name] = done
        else:
            todo.append((name, run_dir, scene))
    if todo:
        # the dearest first (_submit_all starts them in that order): the longest run does not
        # start last while the other workers idle
        todo.sort(key=lambda item: -_particle_steps(item[2]))
        n_workers = int(workers) if workers is not None else max(1, min(cores, len(todo)))
        # threads from the whole sweep's layout, not from what is left: a run resumed alone
        # (the others reused) keeps the thread count, hence the bytes, of an uninterrupted sweep
        threads = int(threads_per_run) if threads_per_run is not None else default_threads(len(named), workers)
        results.update(_submit_all(todo, task, scheduler, n_workers, threads, progress, len(named), on_result,
                                   reused=list(results.values())))
    elif on_result is not None:
        for result in results.values():
            on_result(result)
    return [results[name] for name, _, _ in named]


def _submit_all(todo, task, scheduler, n_workers, threads, progress, total, on_result=None, reused=()):
    from distributed import Client, as_completed

    if scheduler is not None:
        client, cluster = Client(str(scheduler)), None
    else:
        client, cluster = _start_local_cluster(n_workers, threads)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, initial=total - len(todo), unit="run", desc="sweep", file=sys.stderr)
    results, futures, waiting = {}, {}, list(reversed(todo))
    finished = as_completed()

    # On our LocalCluster no more runs out than it has workers, the next as one ends: handed
    # all at once, Dask's scheduler gives each worker its share at once (a few runs are no
    # queue for it), and a worker then works through its own share while another idles, or
    # starts a cheaper run before a dearer one. Held back here, each run starts in ``todo``'s
    # order, dearest first, on the first free worker. An existing cluster gets them all at
    # once, by priority (it may be shared, or scale with the work it is given).
    slots = n_workers if cluster is not None else len(todo)

    def submit_more():
        while waiting and len(futures) < slots:
            rank = len(todo) - len(waiting)
            name, run_dir, scene = waiting.pop()
            future = client.submit(_execute, task, name, scene, run_dir, threads, pure=False, priority=-rank,
                                   key=f"segcal-run-{name}-{time.time_ns()}")
            futures[future] = (name, run_dir)
            finished.add(future)

    try:
        submit_more()
        if on_result is not None:   # the reused runs once the others are on their way
            for result in reused:
                on_result(result)
        for future in finished:
            name, run_dir = futures.pop(future)
            # the next run out before this one's result is looked at: no worker waits for it
            submit_more()
            try:
                result = future.result()
            except Exception as err:  # noqa: BLE001 - the worker died, or the task could not be sent
                result = RunResult(name, run_dir, False, error=f"{type(err).__name__}: {err}",
                                   traceback=traceback.format_exc())
            results[name] = result
            if bar is not None:
                bar.update(1)
                if not result.ok:
                    bar.write(f"sweep: run {name} failed: {result.error}", file=sys.stderr)
            if on_result is not None:
                on_result(result)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return results

"""benchmarks/cut_runs.py: a run cut at a fraction of its length is analysed as the shorter run."""

import math

import pytest

import dem
from compare.presets import Preset
from compare.reproduce import analyse_run


@pytest.fixture(scope="module")
def cut_runs(load_benchmark):
    return load_benchmark("cut_runs")


def test_a_cut_run_reads_as_the_shorter_run(tmp_path, cut_runs):
    scene = dem.Scene.tiny(2.0, n_small=40, t_end=0.16, time={"output_interval": 0.01, "checkpoint_interval": 0.04})
    preset = Preset("tiny", scene, ratios=(2.0,), provisional=True, steady={"n_blocks": 4, "min_tail": 0.5},
                    n_blocks=1)
    dem.simulate(scene, tmp_path / "long", progress=False)
    dem.simulate(scene.replace(time={"t_end": 0.08}), tmp_path / "short", progress=False)

    assert cut_runs.cut_end(scene, 0.5)[0] == pytest.approx(0.08)
    assert cut_runs.cut_end(scene, 0.53)[0] == pytest.approx(0.08)   # down to an output
    (t, row), = cut_runs.cut_rows([(scene, str(tmp_path / "long"), "a")], preset, 0.5, fit_unsteady=True)[0]
    short = analyse_run(tmp_path / "short", preset, size_ratio=2.0, name="a", fit_unsteady=True).row
    assert t == pytest.approx(0.08) and row["t_end"] == pytest.approx(short["t_end"])
    assert math.isfinite(short["peclet"])   # fitted (over its last quarter): numbers to compare
    for key in ("status", "note", "steady", "steady_time", "peclet", "peclet_ci_low", "base", "surface"):
        a, b = row[key], short[key]
        assert (a == b) or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), key
    _, steps = cut_runs.cut_rows([(scene, str(tmp_path / "long"), "a")], preset, 0.5)
    assert steps == scene.particles.n_flowing * round(0.08 / scene.dt)

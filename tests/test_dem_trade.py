"""benchmarks/dem_trade.py: the trade study's sweep files are valid and turn one knob at a time.

No DEM is run here (the study is a benchmark, docs/trade.md).
"""

import pytest

from compare.presets import get_preset
from compare.sweep_spec import load_spec


@pytest.fixture(scope="module")
def trade(load_benchmark):
    return load_benchmark("dem_trade")


def _diff(a, b):
    """Full field names where two scenes differ (size ratio aside)."""
    da, db = a.to_dict(), b.to_dict()
    out = set()
    for sec in da:
        if isinstance(da[sec], dict):
            out |= {f"{sec}.{k}" for k in da[sec] if da[sec][k] != db[sec][k]}
        elif da[sec] != db[sec]:
            out.add(sec)
    return out - {"particles.size_ratio"}


@pytest.mark.parametrize("name", ["paper", "reduced"])
def test_one_knob_at_a_time(trade, tmp_path, name):
    base = trade.get_base(name)
    paths = trade.write_tomls(base, tmp_path)
    ref = load_spec(str(paths["base"]))
    assert ref.preset.name == "paper"
    ref_scene = dict(zip((s.particles.size_ratio for s in ref.scenes().values()), ref.scenes().values()))
    assert sorted(ref_scene) == [1.1, 1.5, 2.0]
    paper = get_preset("paper").scene(2.0)
    paper_values = {k: paper.to_dict()[k.split(".")[0]][k.split(".")[1]] for k in base.scene}
    assert _diff(ref_scene[2.0], paper) == {k for k, v in base.scene.items() if v != paper_values[k]}
    for s in base.settings:
        if not s.dem or s.preset is not None or s.knob in ("base", "candidate"):
            continue
        spec = load_spec(str(paths[s.name]))
        for sc in spec.scenes().values():
            assert _diff(sc, ref_scene[sc.particles.size_ratio]) == set(s.scene), s.name


def test_reduced_base_keeps_the_paper_law(trade):
    base = trade.get_base("reduced")
    assert set(base.scene) == {"box.length", "particles.n_small", "contact.t_c", "start.kind",
                               "start.solid_fraction", "time.t_end", "time.output_interval",
                               "time.checkpoint_interval"}
    # the depth is kept when the box changes: particles per unit length
    per_length = base.scene["particles.n_small"] / base.scene["box.length"]
    for s in base.settings:
        if s.knob == "box":
            assert s.scene["particles.n_small"] / s.scene["box.length"] == pytest.approx(per_length)


def test_the_old_quick_scene_is_the_one_the_extremes_driver_writes_out(trade, load_benchmark, tmp_path):
    """dem_trade's OLD_QUICK (dotted keys over paper-as-run) and extremes.py's extremes_base()
    pin the same scene twice (the benchmarks are scripts that do not import each other):
    kept equal here."""
    import os
    from unittest import mock

    with mock.patch.dict(os.environ):   # the extremes script sets NUMBA_NUM_THREADS for itself
        ex = load_benchmark("extremes")
    base = trade.get_base("reduced")
    paths = trade.write_tomls(base, tmp_path)
    (old,) = [s for s in base.settings if s.scene is trade.OLD_QUICK]
    scenes = load_spec(str(paths[old.name])).scenes().values()
    assert scenes
    for sc in scenes:
        assert sc == ex.extremes_base(sc.particles.size_ratio)

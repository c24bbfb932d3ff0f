"""SWEEP.toml: any Scene field over a list or grid; bad keys refused naming the key; a tiny
sweep end to end (results.csv with the swept columns first)."""

import json
import os
import pathlib

import pandas as pd
import pytest

import dem
from compare.cli import PLAN_RATE, main
from compare.presets import Preset, get_preset
from compare.sweep_spec import load_spec, parse_spec, resolve_field

GRID = """
preset = "quick"
mode = "grid"

[sweep]
size_ratio = [1.5, 2.0]
contact.mu = [0.3, 0.5]

[scene]
time.t_end = 100.0
"""


def test_grid_over_two_fields():
    spec = load_spec(GRID)
    assert spec.fields == ("particles.size_ratio", "contact.mu") and spec.mode == "grid"
    assert [tuple(p.values()) for p in spec.points] == [(1.5, 0.3), (1.5, 0.5), (2.0, 0.3), (2.0, 0.5)]
    scenes = spec.scenes()
    assert list(scenes) == list(spec.names) and len(set(spec.names)) == 4
    s = list(scenes.values())[1]
    assert s.particles.size_ratio == 1.5 and s.contact.mu == 0.5 and s.time.t_end == 100.0
    assert s.box == spec.preset.base.box  # the rest is the quick preset's
    assert spec.names[1] == "p001_size_ratio1.5_mu0.5"


def test_a_size_ratio_sweep_keeps_the_presets_run_length_per_ratio():
    # quick runs 1.1 and 1.2 to t = 1000 (Preset.t_end_by_ratio), the rest to its base t_end;
    # a sweep runs them the same way unless time.t_end is fixed or swept
    base_t_end = get_preset("quick").base.time.t_end
    spec = load_spec('preset = "quick"\n[sweep]\nsize_ratio = [1.1, 2.0]\n')
    t_end = [s.time.t_end for s in spec.scenes().values()]
    assert t_end == [spec.preset.t_end_by_ratio[1.1], base_t_end] and t_end[0] != t_end[1]
    fixed = load_spec('preset = "quick"\n[sweep]\nsize_ratio = [1.1, 2.0]\n[scene]\ntime.t_end = 300.0\n')
    assert [s.time.t_end for s in fixed.scenes().values()] == [300.0, 300.0]


def test_zip_bare_names_quoted_keys_and_mode_inside_sweep():
    spec = load_spec('[sweep]\nmode = "zip"\ninclination = [22, 24, 26]\n"start.kind" = ["mixed", "segregated", "mixed"]\nseed = [1, 2, 3]\n')
    assert spec.mode == "zip" and spec.fields == ("box.inclination", "start.kind", "seed")
    scenes = list(spec.scenes().values())
    assert [s.box.inclination for s in scenes] == [22, 24, 26]
    assert [s.start.kind for s in scenes] == ["mixed", "segregated", "mixed"] and scenes[2].seed == 3


def test_a_fixed_field_valid_only_with_a_swept_one():
    # start.kind = "profile" needs start.peclet, which is swept
    spec = load_spec('[sweep]\nmode = "zip"\nsize_ratio = [1.5, 2.0]\npeclet = [4.1, 4.4]\n'
                     '[scene]\nstart.kind = "profile"\n')
    assert [(s.start.kind, s.start.peclet) for s in spec.scenes().values()] == [("profile", 4.1), ("profile", 4.4)]
    with pytest.raises(ValueError, match=r"scene: start\.peclet: required"):
        load_spec('[sweep]\nsize_ratio = [1.5]\n[scene]\nstart.kind = "profile"\n')


def test_base_preset_selectable():
    spec = load_spec(GRID, preset="paper")
    assert spec.preset.name == "paper" and list(spec.scenes().values())[0].particles.n_small == 5000
    assert parse_spec({"preset": "paper-as-run", "sweep": {"mu": [0.4]}}).preset.base.contact.t_c > 0.02


@pytest.mark.parametrize("text, key", [
    ("[sweep]\ncontact.muu = [0.3]", "sweep.contact.muu"),
    ("[sweep]\ncontakt.mu = [0.3]", "sweep.contakt.mu"),
    ("[sweep]\nkind = ['mixed']", "sweep.kind"),           # base.kind or start.kind
    ("[sweep]\nfoo = [1]", "sweep.foo"),
    ("[sweep]\nsize_ratio = 1.5", "sweep.size_ratio"),      # not a list
    ("[sweep]\nsize_ratio = []", "sweep.size_ratio"),
    ("[sweep]\nsize_ratio = [1.5, 1.5]", "sweep.size_ratio"),
    ("[sweep]\ncontact.mu = [0.3, -1.0]", "sweep.contact.mu"),
    ("[sweep]\nsize_ratio = [9.0]", "sweep.size_ratio"),
    ("[sweep]\nmu = [0.3]\n[scene]\nbox.lenght = 20.0", "scene.box.lenght"),
    ("[sweep]\nmu = [0.3]\n[scene]\ncontact.mu = 0.4", "sweep.mu"),  # swept and fixed
    ("[sweep]\nmu = [0.3]\n[analysis]\nwidht = 0.5", "analysis.widht"),
    ("mode = 'cube'\n[sweep]\nmu = [0.3]", "mode"),
    ("preset = 'fast'\n[sweep]\nmu = [0.3]", "preset"),
    ("output = 'x'\n[sweep]\nmu = [0.3]", "output"),
    ("[scene]\nseed = 2", "sweep"),                          # nothing swept
    ("mode = 'zip'\n[sweep]\nmu = [0.3, 0.4]\nseed = [1]", "zip"),
    ("[sweep]\nsize_ratio = [2.2]\n[scene]\nbox.length = 4.3", "box.length"),  # too short a box for 2.2
    ("[sweep\nmu = [0.3]", "sweep file"),
])
def test_bad_specs_name_the_key(text, key):
    with pytest.raises(ValueError) as err:
        load_spec(text)
    assert key in str(err.value)


def test_resolve_field():
    assert resolve_field("size_ratio") == "particles.size_ratio"
    assert resolve_field("contact.r_c") == "contact.r_c" and resolve_field("seed") == "seed"
    with pytest.raises(ValueError, match="base.kind, start.kind"):
        resolve_field("kind")


def test_file_and_cli_dry_run(tmp_path, capsys, monkeypatch):
    path = tmp_path / "mu.toml"
    path.write_text(GRID)
    spec = load_spec(path)
    assert spec.out == "sweep-mu"
    assert main(["sweep", str(path), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "4 runs (grid)" in out and "contact.mu=0.5" in out
    # the planned cost: each run's flowing particles x steps, and their sum
    from compare.sweep import _particle_steps

    costs = [_particle_steps(s) for s in spec.scenes().values()]
    assert f"{costs[0]:.3g} particle-steps)" in out.splitlines()[0]
    assert f"planned: {sum(costs):.3g} flowing particle-steps" in out
    assert main(["sweep", str(path), "--dry-run", "--realisations", "3", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "4 runs x 3 realisations (grid)" in out and f"planned: {3 * sum(costs):.3g}" in out
    minutes = 3 * sum(costs) / PLAN_RATE / 60
    assert f"{minutes:.0f} core-minutes of DEM, {minutes:.0f} min on 1 worker" in out
    monkeypatch.chdir(tmp_path)
    seeds = tmp_path / "seeds.toml"
    seeds.write_text("[sweep]\nseed = [0, 1]\n")
    assert main(["sweep", str(seeds), "--realisations", "2"]) == 2   # refused before anything runs
    assert "already sweeps seed" in capsys.readouterr().err and not (tmp_path / "sweep-seeds").exists()
    path.write_text("[sweep]\ncontact.muu = [0.3]\n")
    assert main(["sweep", str(path)]) == 2
    assert "sweep.contact.muu" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2


def test_tiny_sweep_end_to_end(tmp_path):
    from distributed import LocalCluster

    from compare.reproduce import sweep

    base = dem.Scene.tiny(1.5, n_small=40, t_end=0.04, time={"output_interval": 0.01, "checkpoint_interval": 0.04})
    tiny = Preset("tiny", base, ratios=(1.5,), steady={"n_blocks": 4, "min_tail": 0.5}, n_blocks=1)
    spec = parse_spec({"sweep": {"contact": {"mu": [0.3, 0.5]}}, "scene": {"seed": 3}}, preset=tiny)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        rep = sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, echo=lambda s: None)
    table = pd.read_csv(tmp_path / "results.csv")
    assert list(table.columns[:3]) == ["contact.mu", "size_ratio", "peclet"]
    assert list(table["contact.mu"]) == [0.3, 0.5] and len(rep.runs) == 2 and all(r.ok for r in rep.runs)
    assert all(not s for s in table.steady)  # 0.04 time units: flagged, never fitted quietly
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["sweep"]["sweep"] == {"contact.mu": [0.3, 0.5]}
    assert [r["scene"]["contact"]["mu"] for r in record["runs"]] == [0.3, 0.5]
    assert all(r["scene"]["seed"] == 3 for r in record["runs"])
    assert all(os.path.exists(os.path.join(r.run_dir, "profiles.nc")) for r in rep.runs)
    assert (tmp_path / "sweep_peclet.png").exists() and record["figures"] == {"sweep_peclet": "ok"}


def test_tiny_sweep_with_realisations_combines_each_point(tmp_path):
    from distributed import LocalCluster

    from compare.reproduce import sweep

    base = dem.Scene.tiny(1.5, n_small=40, t_end=0.04, time={"output_interval": 0.01, "checkpoint_interval": 0.04})
    tiny = Preset("tiny", base, ratios=(1.5,), steady={"n_blocks": 4, "min_tail": 0.5}, n_blocks=1)
    spec = parse_spec({"sweep": {"contact": {"mu": [0.3, 0.5]}}, "scene": {"seed": 3}}, preset=tiny)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        rep = sweep(spec, tmp_path, scheduler=cluster.scheduler_address, progress=False, echo=lambda s: None,
                    realisations=2, fit_unsteady=True)
    runs = pd.read_csv(tmp_path / "runs.csv")
    assert list(runs.columns[:2]) == ["contact.mu", "seed"]
    assert list(runs["contact.mu"]) == [0.3, 0.3, 0.5, 0.5] and list(runs.seed) == [3, 4, 3, 4]
    table = pd.read_csv(tmp_path / "results.csv")
    assert list(table["contact.mu"]) == [0.3, 0.5] and list(table.n_runs) == [2, 2]
    for mu, row in zip((0.3, 0.5), table.itertuples()):
        own = runs[runs["contact.mu"] == mu]
        fitted = own[own.fitted]
        assert row.n_realisations == len(fitted)
        if len(fitted):
            assert row.peclet == pytest.approx(fitted.peclet.mean(), rel=1e-4)   # the csv keeps 6 digits
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["realisations"] == 2 and len(record["run_rows"]) == 4
    assert sorted(r["scene"]["seed"] for r in record["runs"]) == [3, 3, 4, 4]
    assert len(rep.analyses) == 4
    with pytest.raises(ValueError, match="already sweeps seed"):
        sweep(parse_spec({"sweep": {"seed": [1, 2]}}, preset=tiny), tmp_path / "x", realisations=2)
    with pytest.raises(ValueError, match="realisations = 0"):
        sweep(spec, tmp_path / "y", realisations=0)


def test_reproduce_dry_run_lists_the_preset_s_runs_and_their_cost(tmp_path, capsys, monkeypatch):
    from compare.sweep import _particle_steps

    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "--preset", "depth14-box20", "--dry-run", "--realisations", "2"]) == 0
    out = capsys.readouterr().out
    scenes = get_preset("depth14-box20").scenes(2)
    lines = out.splitlines()
    assert [ln.split()[0] for ln in lines[:20]] == list(scenes) and "ratio1.1-seed1" in scenes
    first = scenes["ratio1.1-seed0"]
    assert lines[0] == (f"ratio1.1-seed0 ({first.n_flowing} flowing, t_end 4000: "
                        f"{_particle_steps(first):.3g} particle-steps)")
    assert f"planned: {sum(map(_particle_steps, scenes.values())):.3g} flowing particle-steps" in out
    assert "20 runs, preset 'depth14-box20'" in out and not (tmp_path / "reproduce").exists()   # nothing run
    assert main(["reproduce", "--preset", "depth14-box20", "--dry-run", "--t-end-factor", "1.5"]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith(f"ratio1.1 ({first.n_flowing} flowing, t_end 6000:")
    assert main(["reproduce", "--dry-run", "--t-end-factor", "-1"]) == 2
    assert "t_end_factor = -1.0: must be a number > 0" in capsys.readouterr().err


@pytest.mark.parametrize("path", sorted((pathlib.Path(__file__).parent.parent / "docs" / "sweeps").glob("*.toml")),
                         ids=lambda p: p.name)
def test_the_documented_sweep_files_load(path):
    """Every sweep file docs/ tells users to run parses against today's presets and scenes."""
    spec = load_spec(path)
    scenes = spec.scenes()
    assert scenes and all(isinstance(s, dem.Scene) for s in scenes.values())
    assert spec.out.startswith("runs/")   # documented sweeps write under runs/, which git ignores


def test_t_end_factor_carries_a_finished_sweep_further_in_its_directories(tmp_path):
    """--t-end-factor: the same run directories continued from their checkpoints (not made
    again), the table's swept t_end the one run; back at 1 the runs are reused and cut."""
    from distributed import LocalCluster

    from compare import cli
    from compare.reproduce import scaled_lengths, sweep
    from compare.sweep import _particle_steps

    base = dem.Scene.tiny(1.5, n_small=40, t_end=0.04, time={"output_interval": 0.01, "checkpoint_interval": 0.02})
    tiny = Preset("tiny", base, ratios=(1.5,), steady={"n_blocks": 4, "min_tail": 0.5}, n_blocks=1)
    spec = parse_spec({"mode": "zip", "sweep": {"time.t_end": [0.02, 0.03], "contact.mu": [0.3, 0.5]}}, preset=tiny)
    kw = dict(progress=False, echo=lambda s: None)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        first = sweep(spec, tmp_path, scheduler=cluster.scheduler_address, **kw)
        # the dry run of the longer set sees what the directory holds: half of each run is left
        scenes = scaled_lengths(spec.scenes(), 2)
        reached = cli._reached(scenes, tmp_path)
        assert list(reached.values()) == pytest.approx([0.02, 0.03])
        half = sum(map(_particle_steps, scenes.values())) / 2
        assert f"left after what {tmp_path} holds: {half:.3g} flowing particle-steps" in cli._left_text(
            scenes, reached, tmp_path, 1)
        longer = sweep(spec, tmp_path, scheduler=cluster.scheduler_address, t_end_factor=2, **kw)
        # back at the preset's lengths the dry run says the runs are past them, and nothing is left
        past = cli._reached(spec.scenes(), tmp_path)
        assert list(past.values()) == pytest.approx([0.04, 0.06])
        assert cli._reached_text(past["p000_t_end0.02_mu0.3"], 0.02) == (
            "; run to t = 0.04 already, past its 0.02 (reused, analysed to 0.02)")
        assert "holds: 0 flowing particle-steps" in cli._left_text(spec.scenes(), past, tmp_path, 1)
        again = sweep(spec, tmp_path, scheduler=cluster.scheduler_address, **kw)
    assert [r.run_dir for r in longer.runs] == [r.run_dir for r in first.runs]
    assert not any(r.reused for r in longer.runs) and all(r.reused for r in again.runs)
    for r in longer.runs:
        with open(os.path.join(r.run_dir, "log.txt")) as f:
            assert "resume at step" in f.read()
    assert [row["time.t_end"] for row in longer.rows] == pytest.approx([0.04, 0.06])
    assert [row["t_end"] for row in longer.rows] == pytest.approx([0.04, 0.06], abs=base.dt)
    assert [row["t_end"] for row in again.rows] == pytest.approx([0.02, 0.03], abs=base.dt)
    assert json.loads((tmp_path / "results.json").read_text()).get("t_end_factor") is None
    table = pd.read_csv(tmp_path / "results.csv")
    assert list(table["time.t_end"]) == [0.02, 0.03]


def test_scaled_lengths_round_up_to_the_output_interval_and_refuse_bad_factors():
    from compare.reproduce import scaled_lengths

    scene = dem.Scene.tiny(1.5, n_small=40, t_end=0.04, time={"output_interval": 0.01})
    assert scaled_lengths({"a": scene}, 1) == {"a": scene}
    assert scaled_lengths({"a": scene}, 1.6)["a"].time.t_end == pytest.approx(0.07)   # 0.064 rounded up
    assert scaled_lengths({"a": scene}, 0.5)["a"].time.t_end == pytest.approx(0.02)
    for bad in (0, -1.5, float("nan"), float("inf"), True, "2"):
        with pytest.raises(ValueError, match="t_end_factor"):
            scaled_lengths({"a": scene}, bad)


def test_series_fields_leave_out_a_run_length_that_follows_the_ratio():
    from compare.sweep_spec import series_fields

    fields = ["particles.size_ratio", "time.t_end", "contact.mu"]
    zipped = [{"particles.size_ratio": r, "time.t_end": t, "contact.mu": 0.5} for r, t in ((1.1, 9000), (2.0, 1500))]
    assert series_fields(zipped, fields, "particles.size_ratio") == ["contact.mu"]
    grid = [{**r, "time.t_end": t} for r in zipped for t in (1000, 2000)]
    assert series_fields(grid, fields, "particles.size_ratio") == ["time.t_end", "contact.mu"]
    # a physical field zipped with the ratio still makes its own series
    paired = [{"particles.size_ratio": r, "contact.mu": m} for r, m in ((1.5, 0.3), (2.0, 0.5))]
    assert series_fields(paired, ["particles.size_ratio", "contact.mu"], "particles.size_ratio") == ["contact.mu"]


@pytest.mark.parametrize("command", ["solve", "render", "profiles", "fit", "run", "export", "reproduce", "sweep"])
def test_every_command_s_help_prints(command, capsys):
    """argparse formats help with %: a bare % in a help text breaks --help (it did, once)."""
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0 and command in capsys.readouterr().out

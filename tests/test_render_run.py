"""``segcal render RUN_DIR --t T --out FILE.png`` and ``dem.render.render_run`` on a run directory."""

import numpy as np
import pytest

from compare.cli import main
from dem.render import render_run
from dem.snapshots import Snapshot, snapshot_path, write_snapshot


def _write_run(run_dir, times=(1.0, 5.0)):
    rng = np.random.default_rng(0)
    n_small, n_large, n_base = 20, 4, 10
    n = n_small + n_large + n_base
    for k, t in enumerate(times):
        positions = np.c_[rng.uniform(0, 10, n), rng.uniform(0, 4, n),
                          np.r_[rng.uniform(1, 3, n_small), rng.uniform(3, 5, n_large), np.zeros(n_base)]]
        zeros = np.zeros((n, 3))
        snap = Snapshot(t=t, step=100 * k, positions=positions, velocities=zeros,
                        angular_velocities=zeros,
                        diameters=np.r_[np.ones(n_small), np.full(n_large, 2.0), np.ones(n_base)],
                        species=np.r_[np.zeros(n_small), np.ones(n_large), np.full(n_base, 2)].astype(np.int8),
                        box_length=10.0, box_width=4.0, inclination=25.0, wall_z=np.nan,
                        contact_i=np.zeros(0, np.int64), contact_j=np.zeros(0, np.int64),
                        contact_force=np.zeros((0, 3)), contact_branch=np.zeros((0, 3)))
        write_snapshot(snapshot_path(run_dir, k), snap)


def test_render_run_picks_the_nearest_time(tmp_path):
    _write_run(tmp_path)
    image, t = render_run(tmp_path, 4.0, window_size=(120, 80), style="points")
    assert t == 5.0 and image.shape == (80, 120, 3)


def test_cli_render_writes_the_png(tmp_path, capsys):
    _write_run(tmp_path / "run")
    out = tmp_path / "snap.png"
    rc = main(["render", str(tmp_path / "run"), "--t", "1", "--out", str(out), "--size", "160x100"])
    assert rc == 0 and out.exists() and out.stat().st_size > 500
    assert "t = 1" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["--size", "big"], "--size"),
    (["--t", "nan"], "t must be"),
])
def test_cli_render_bad_input(tmp_path, capsys, argv, match):
    _write_run(tmp_path / "run")
    args = ["render", str(tmp_path / "run"), "--t", "1", "--out", str(tmp_path / "x.png")]
    rc = main(args + argv)
    assert rc == 2 and match in capsys.readouterr().err


def test_cli_render_missing_run(tmp_path, capsys):
    rc = main(["render", str(tmp_path / "nowhere"), "--t", "1"])
    assert rc == 2 and "run_dir" in capsys.readouterr().err

"""segcal --help and segcal solve."""

import subprocess
import sys

import xarray as xr

from compare.cli import main


def test_help_lists_solve():
    out = subprocess.run([sys.executable, "-m", "compare.cli", "--help"], capture_output=True, text=True, check=True)
    assert "solve" in out.stdout


def test_solve_writes_plot_and_data(tmp_path, capsys):
    png = tmp_path / "phi.png"
    assert main(["solve", "--S-r", "7.35", "--nz", "40", "--t-end", "0.3", "--n-times", "3", "--out", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert "eq. (7)" in capsys.readouterr().out
    nc = tmp_path / "phi.nc"
    assert main(["solve", "--S-r", "2", "--nz", "20", "--t-end", "0.1", "--n-times", "2", "--out", str(nc)]) == 0
    phi = xr.open_dataarray(nc)
    assert phi.dims == ("t", "z") and phi.sizes == {"t": 2, "z": 20}


def test_solve_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["solve", "--D-r", "-1", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "D_r" in err and "must" in err


def test_exit_status_of_reproduce_and_sweep():
    """4 for a failure, 3 for a run not steady; a stopped flow is 3 for reproduce, a result (0)
    for a sweep (one over the inclination stops flows on purpose)."""
    from types import SimpleNamespace

    from compare.cli import _exit_status

    def rep(*rows):
        return SimpleNamespace(analyses={str(k): SimpleNamespace(row=r) for k, r in enumerate(rows)})

    ok = {"status": "ok", "steady": True}
    stopped = {"status": "arrested", "steady": False}
    creeping = {"status": "not steady, fitted", "steady": False}
    failed = {"status": "run failed", "steady": False}
    assert _exit_status(rep(ok, ok)) == 0
    assert _exit_status(rep(ok, stopped)) == 3 and _exit_status(rep(ok, stopped), arrested_ok=True) == 0
    assert _exit_status(rep(stopped, creeping), arrested_ok=True) == 3
    assert _exit_status(rep(stopped, failed), arrested_ok=True) == 4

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

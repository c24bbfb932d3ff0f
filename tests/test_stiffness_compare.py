"""benchmarks/stiffness_compare.py: P_s by t_c from sweeps' results.csv, means over the reference."""

import os

import pandas as pd
import pytest


@pytest.fixture(scope="module")
def stiffness(load_benchmark):
    return load_benchmark("stiffness_compare")


def _sweep(path, rows):
    os.makedirs(path)
    cols = ["size_ratio", "contact.t_c", "seed", "peclet", "peclet_ci_low", "peclet_ci_high", "velocity", "status"]
    pd.DataFrame(rows, columns=cols).to_csv(os.path.join(path, "results.csv"), index=False)


def test_means_over_the_reference_and_unsteady_runs_left_out(tmp_path, stiffness, capsys):
    _sweep(tmp_path / "a", [(1.5, 0.02, 0, 6.0, 5.5, 6.5, 4.0, "ok"), (1.5, 0.02, 1, 7.0, 6.5, 7.5, 4.2, "ok"),
                            (1.5, 0.05, 0, 4.55, 4.0, 5.0, 5.0, "ok")])
    _sweep(tmp_path / "b", [(1.5, 0.01, 0, 7.8, 7.3, 8.3, 3.5, "ok"),
                            (1.5, 0.01, 1, 99.0, 0.0, 200.0, 3.4, "not steady")])   # left out
    out = tmp_path / "p.png"
    stiffness.main([str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)])
    lines = {tuple(c.strip() for c in line.split("|")[1:3]): line for line in capsys.readouterr().out.splitlines()
             if line.startswith("| 1.5")}
    assert "| 6.50 | 1.00 | 4.10 |" in lines["1.5", "0.02"]      # mean of the two seeds, mean velocity
    assert "| 4.55 | 0.70 |" in lines["1.5", "0.05"]
    assert "| 7.80 | 1.20 | 3.50 |" in lines["1.5", "0.01"]      # the unsteady seed is not in the mean
    assert out.stat().st_size > 0 and (tmp_path / "p.pdf").exists()


def test_a_sweep_not_over_t_c_is_refused(tmp_path, stiffness):
    os.makedirs(tmp_path / "c")
    pd.DataFrame({"size_ratio": [1.5], "peclet": [6.0]}).to_csv(tmp_path / "c" / "results.csv", index=False)
    with pytest.raises(SystemExit, match="contact.t_c"):
        stiffness.main([str(tmp_path / "c")])

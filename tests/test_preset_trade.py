"""benchmarks/preset_trade.py: the presets' P_s over a reference's, weighted by the sets a row
stands for, against their minutes and the issues' 10% and 15 min."""

import pandas as pd
import pytest


@pytest.fixture(scope="module")
def trade(load_benchmark):
    return load_benchmark("preset_trade")


def _tables(tmp_path, peclet_rows, minute_rows):
    p, m = tmp_path / "p.csv", tmp_path / "m.csv"
    pd.DataFrame(peclet_rows, columns=["preset", "seeds", "size_ratio", "peclet", "source"]).to_csv(p, index=False)
    pd.DataFrame(minute_rows, columns=["preset", "minutes_low", "minutes_high", "source"]).to_csv(m, index=False)
    return ["--peclet", str(p), "--minutes", str(m)]


def test_ratios_over_the_weighted_reference_and_the_verdict(tmp_path, trade, capsys):
    args = _tables(tmp_path, [
        ("ref", "0", 1.5, 6.0, ""), ("ref", "1,2", 1.5, 9.0, ""),      # weighted mean (6 + 2 * 9) / 3 = 8
        ("ref", "0", 2.0, 10.0, ""),
        ("fast", "0", 1.5, 8.4, ""), ("fast", "0", 2.0, 10.5, ""),     # 1.05, 1.05, in 12 min: both
        ("off", "0", 1.5, 9.2, ""), ("off", "0", 2.0, 10.0, ""),       # 1.15 at 1.5
        ("slow", "0", 1.5, 8.0, ""), ("slow", "0", 2.0, 10.0, "")],    # exact, but 30 min
        [("fast", 8.0, 12.0, ""), ("off", 5.0, 5.0, ""), ("slow", 30.0, 30.0, ""), ("ref", 60.0, 60.0, "")])
    out = tmp_path / "img" / "t.png"
    summary = trade.main(args + ["--reference", "ref", "--out", str(out)])
    assert summary["fast"]["mean"] == pytest.approx(1.05) and summary["fast"]["both"]
    assert summary["off"]["max"] == pytest.approx(1.15) and summary["off"]["n_outside"] == 1
    assert not summary["off"]["both"] and not summary["slow"]["both"] and summary["slow"]["n_outside"] == 0
    assert "ref" not in summary
    text = capsys.readouterr().out
    assert "| off | 5 | 1.15* | 1.00 | 1.00-1.15 | 1.07 | no |" in text
    assert "| fast | 8-12 | 1.05 | 1.05 | 1.05-1.05 | 1.05 | yes |" in text
    assert out.stat().st_size > 0 and (tmp_path / "img" / "t.pdf").exists()


def test_an_unknown_reference_and_a_bad_tolerance_are_refused(tmp_path, trade):
    args = _tables(tmp_path, [("a", "0", 1.5, 6.0, "")], [("a", 1.0, 1.0, "")])
    with pytest.raises(SystemExit, match="--reference 'paper': no rows of that preset"):
        trade.main(args + ["--reference", "paper"])
    with pytest.raises(SystemExit, match="--tolerance"):
        trade.main(args + ["--reference", "a", "--tolerance", "1.5"])


def test_the_committed_tables_load(trade):
    """docs/data's tables: every preset with P_s has its minutes, and the default reference has rows."""
    summary = trade.main([])
    assert {"quick", "depth14-box20"} <= set(summary)
    assert all(s["minutes"][0] <= s["minutes"][1] for s in summary.values())

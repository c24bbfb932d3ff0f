"""compare.realisations: several realisations of each ratio combined, the interval widened by
their scatter (the Birge ratio pooled over the ratios); coverage checked by brute force."""

import math

import numpy as np
import pytest
from scipy import stats

from compare.realisations import combine_realisations, scatter_factor


def _row(ratio, p, se, status="ok", run="r", **extra):
    row = {"size_ratio": ratio, "peclet": p, "peclet_stderr": se, "peclet_ci_low": p - 2 * se,
           "peclet_ci_high": p + 2 * se, "peclet_dense": p, "peclet_dense_stderr": se, "phi0": 0.5,
           "base": 1.0, "surface": 10.0, "dense_surface": 9.0, "steady_time": 100.0, "steady": status == "ok",
           "fitted": status in ("ok", "not steady, fitted"), "status": status, "note": "", "run": run}
    row.update(extra)
    return row


def test_agreeing_realisations_keep_their_errors():
    rows = [_row(1.5, p, 0.5) for p in (8.0, 8.2, 7.9)] + [_row(2.0, p, 0.5) for p in (9.0, 9.3, 9.1)]
    out, scatter = combine_realisations(rows)
    assert [r["size_ratio"] for r in out] == [1.5, 2.0]
    assert scatter["peclet"]["factor"] == 1.0 and scatter["peclet"]["birge_ratio"] < 1
    a = out[0]
    assert a["peclet"] == pytest.approx(np.mean([8.0, 8.2, 7.9]))
    se = math.sqrt(3 * 0.25) / 3
    assert a["peclet_stderr"] == pytest.approx(se)
    assert a["peclet_ci_high"] - a["peclet"] == pytest.approx(stats.norm.ppf(0.975) * se)
    assert a["n_realisations"] == a["n_runs"] == 3 and a["status"] == "ok"
    assert a["peclet_spread"] == pytest.approx(np.std([8.0, 8.2, 7.9], ddof=1))


def test_scattered_realisations_widen_the_interval_by_the_pooled_birge_ratio():
    rows = [_row(1.5, p, 0.1) for p in (7.0, 8.0, 9.0)] + [_row(2.0, p, 0.1) for p in (9.0, 10.0)]
    out, scatter = combine_realisations(rows)
    sc = scatter["peclet"]
    chi2 = (1 + 0 + 1) / 0.01 + (0.25 + 0.25) / 0.01     # about the weighted means 8.0 and 9.5
    assert sc["chi2"] == pytest.approx(chi2) and sc["dof"] == 3
    assert sc["factor"] == pytest.approx(math.sqrt(chi2 / 3))
    a = out[0]
    se = sc["factor"] * math.sqrt(3 * 0.01) / 3
    assert a["peclet_stderr"] == pytest.approx(se)
    assert a["peclet_ci_low"] == pytest.approx(8.0 - stats.t.ppf(0.975, 3) * se)


def test_failed_and_unsteady_realisations():
    rows = [_row(1.5, 8.0, 0.3, run="r1.5-s0"),
            _row(1.5, math.nan, math.nan, status="run failed", run="r1.5-s1", note="interrupted"),
            _row(1.5, 8.4, 0.3, run="r1.5-s2"),
            _row(2.0, 5.0, 0.3, status="not steady"), _row(2.0, 6.0, 0.3, status="not steady, fitted")]
    rows[3]["fitted"] = False
    out, _ = combine_realisations(rows)
    a, b = out
    # the row names the realisation that failed, and whose note is whose
    assert a["status"] == "1 of 3 realisations not steady or failed (r1.5-s1)" and a["steady"]
    assert a["note"] == "r1.5-s1: interrupted" and a["run"] == "r1.5-s0, r1.5-s1, r1.5-s2"
    assert a["n_realisations"] == 2 and a["peclet"] == pytest.approx(8.2)
    assert not b["steady"] and b["status"] == "not steady, fitted" and b["peclet"] == pytest.approx(6.0)


def test_a_combined_row_keeps_the_fewest_blocks_of_its_realisations():
    """The short-window warning of one realisation survives the combination (it was NaN)."""
    from compare.reproduce import MIN_INTERVAL_BLOCKS, _row_text

    rows = [_row(1.5, 8.0, 0.3, peclet_blocks=5), _row(1.5, 8.4, 0.3, peclet_blocks=2),
            _row(2.0, 9.0, 0.3, peclet_blocks=5), _row(2.0, 9.2, 0.3, peclet_blocks=float("nan")),
            _row(2.0, 9.1, 0.3, status="run failed", peclet_blocks=1)]
    a, b = combine_realisations(rows)[0]
    assert a["peclet_blocks"] == 2 < MIN_INTERVAL_BLOCKS and b["peclet_blocks"] == 5   # failed runs not counted
    assert "rests on 2 independent blocks" in _row_text({**a, "peclet_halves_z": 0.0})
    assert math.isnan(combine_realisations([_row(1.5, 8.0, 0.3)])[0][0]["peclet_blocks"])


def test_scatter_factor_needs_two_realisations_somewhere():
    sc = scatter_factor([[_row(1.5, 8.0, 0.3)], [_row(2.0, 9.0, 0.3)]])
    assert math.isnan(sc["birge_ratio"]) and sc["factor"] == 1.0 and sc["dof"] == 0


@pytest.mark.parametrize("between", [0.0, 0.6])
def test_combined_intervals_cover_the_true_value(between):
    """Brute force: ten ratios, three realisations each, every realisation off by a shared
    'quenched' term (sd ``between``) plus its time-average noise (sd = its stated se);
    95% of the combined intervals hold the true P_s, with and without the extra scatter
    (the single-run errors alone would cover far less when between = 0.6 > se)."""
    rng = np.random.default_rng(7)
    truth = np.linspace(3.0, 9.0, 10)
    hits, naive = 0, 0
    n = 0
    for _ in range(300):
        rows = []
        for ratio, p in zip(np.linspace(1.1, 2.0, 10), truth):
            for _k in range(3):
                se = rng.uniform(0.15, 0.35)
                rows.append(_row(float(ratio), p + between * rng.standard_normal() + se * rng.standard_normal(), se))
        out, _ = combine_realisations(rows, columns=("peclet",))
        for row, p in zip(out, truth):
            hits += row["peclet_ci_low"] <= p <= row["peclet_ci_high"]
            se0 = row["peclet_stderr"] / _["peclet"]["factor"]
            naive += abs(row["peclet"] - p) <= 1.96 * se0
            n += 1
    assert 0.93 <= hits / n <= 0.985
    if between > 0:
        assert naive / n < 0.75      # what the single-run errors alone would claim


def test_the_report_names_each_flagged_ratio_and_its_runs():
    """Combined over seeds, a flagged row is a ratio: the report names it and the realisation
    that was not steady, not all the ratio's runs as if each had failed."""
    from types import SimpleNamespace

    from compare.reproduce import _report

    rows = [_row(1.1, 3.0, 0.1, run="ratio1.1-seed0"), _row(1.1, math.nan, math.nan, status="not steady",
                                                            run="ratio1.1-seed1"),
            _row(1.1, 3.1, 0.1, run="ratio1.1-seed2"), _row(2.0, 7.0, 0.3, run="ratio2.0-seed0"),
            _row(2.0, 7.2, 0.3, run="ratio2.0-seed1"), _row(2.0, 7.1, 0.3, run="ratio2.0-seed2")]
    combined, _ = combine_realisations(rows)

    def report(rows):
        lines = []
        _report(SimpleNamespace(saturation={}, rows=rows, figures={}, out_dir="OUT", wall_time=1.0),
                lines.append)
        return lines

    assert ("reproduce: 1 ratio(s) flagged in results.csv: ratio 1.1: 1 of 3 realisations not steady or "
            "failed (ratio1.1-seed1)") in report(combined)
    single = [_row(1.1, math.nan, math.nan, status="not steady", run="ratio1.1"),
              _row(2.0, 7.0, 0.3, run="ratio2.0")]
    assert "reproduce: 1 run(s) not steady or failed (flagged in results.csv): ratio1.1" in report(single)

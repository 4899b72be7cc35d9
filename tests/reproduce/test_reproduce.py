"""results/ cannot go stale: the committed reproduction numbers equal what the code computes now.

Recomputes, at reduced size, every deterministic number of results/reproduction.json
(exact H2 / steady-state values, the seed-0 simulation, the studies) and the
learned design at mu = 20 %, and checks REPORT.md and the figures it embeds exist.
"""

import json
import os
import re

import numpy as np
import pytest

import tmdopt
from tmdopt.reproduce import paper as R
from tmdopt.reproduce import report as RR

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the checkout (this file is in tests/<layer>/)
RESULTS = os.path.join(ROOT, "results")


@pytest.fixture(scope="module")
def committed():
    with open(os.path.join(RESULTS, "reproduction.json")) as f:
        return json.load(f)


def close(a, b, rtol=1e-9, atol=1e-9):
    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=rtol, atol=atol)


def test_paper_numbers_and_tables_1_3(committed):
    for mu in R.MUS:
        assert committed["table4"][str(mu)]["paper"] == list(R.PAPER_TABLE4[mu])
        assert committed["table5"][str(mu)]["paper"] == list(R.PAPER_TABLE5[mu])
    close([r[1:] for r in committed["table1"]][0][:2], [r[1:] for r in R.table1()[1]][0][:2])
    close(committed["table3"], R.table3()[1])


@pytest.mark.slow
def test_exact_columns(committed):
    car, road, sine = tmdopt.QuarterCar.paper(), tmdopt.ISO8608(R.ROAD_CLASS, R.SPEED), tmdopt.Sine()
    formula = [tmdopt.paper_tmd(mu, car) for mu in R.MUS]
    h2 = R.h2_improvements(car, formula, road)
    band = R.band_improvements(car, formula, road)
    steady = R.sine_improvements(car, formula, sine)
    for i, mu in enumerate(R.MUS):
        close(committed["table4"][str(mu)]["formula_h2"], h2[i])
        close(committed["table4"][str(mu)]["formula_band"], band[i], rtol=1e-7)
        close(committed["table5"][str(mu)]["formula_steady"], steady[i])
    study = R.stiffness_ratio_study()
    for k, v in study.items():
        close(committed["stiffness_ratio"][k], v)
    close(committed["speed_sweep"], R.speed_sweep()[1], rtol=1e-7)
    assert committed["paper_max_real_eig"] == pytest.approx(R.paper_matrices_max_real_eig(), rel=1e-9)


@pytest.mark.slow
def test_time_domain_columns(committed):
    car, road = tmdopt.QuarterCar.paper(), tmdopt.ISO8608(R.ROAD_CLASS, R.SPEED)
    formula = [tmdopt.paper_tmd(mu, car) for mu in R.MUS]
    seed0, _, _ = R.time_domain_improvements(formula, road, (R.SEED,))
    rest = R.sine_from_rest(formula)
    for i, mu in enumerate(R.MUS):
        close(committed["table4"][str(mu)]["formula_td_seed0"], seed0[i], rtol=1e-6, atol=1e-6)
        close(committed["table5"][str(mu)]["formula_from_rest"], rest[i], rtol=1e-6, atol=1e-6)


@pytest.mark.slow
def test_learned_column_at_mu_20(committed):
    from tmdopt.tuning.optimize import optimize

    r = optimize(0.2, tmdopt.QuarterCar.paper(), tmdopt.ISO8608(R.ROAD_CLASS, R.SPEED), starts=16, seed=R.SEED)
    assert r.feasible and r.converged
    imp = R.h2_improvements(tmdopt.QuarterCar.paper(), [r.design.tmd], tmdopt.ISO8608(R.ROAD_CLASS, R.SPEED))[0]
    # fewer starts than the committed run: the same optimum to 1e-4 percentage points
    close(committed["table4"]["0.2"]["learned_h2"], imp, rtol=0, atol=1e-4)
    assert committed["table4"]["0.2"]["learned_feasible"]


def test_report_embeds_existing_files(committed):
    with open(os.path.join(RESULTS, "REPORT.md"), encoding="utf-8") as f:
        text = f.read()
    assert "Does the claim hold?" in text
    for name in re.findall(r"\]\(([^)]+\.png)\)", text):
        path = os.path.join(RESULTS, name)
        assert os.path.exists(path), name
        assert os.path.getsize(path) < 300_000, name
    t20 = committed["table4"]["0.2"]["formula_h2"]
    assert " / ".join(f"{x:.1f}" for x in t20) in text


@pytest.mark.parametrize("out", ["/etc/passwd", "/nonexistent-dir/results", "/etc/passwd/results"])
def test_bad_out_exit_2_before_work(out, capsys, monkeypatch):
    def no_work(*a, **k):
        raise AssertionError("reproduce computed before checking --out")

    import tmdopt.cli.reproduce as C

    monkeypatch.setattr(C, "compute", no_work)
    assert C.main(["--out", out, "--quick"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert captured.err.startswith("python -m tmdopt.reproduce: error: --out: ") and "Traceback" not in captured.err


def test_report_sections_in_order(committed):
    text = RR.report(committed, {})
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    assert heads[:4] == ["## Table 1 and Table 3", "## Table 4 — random road, % RMS improvement over the passive car",
                         "## Table 5 — 0.06 m, 2 Hz sine, % RMS improvement over the passive car",
                         "## Section 4.3 — stiffness ratio K_s / M_b (Figures 12–17 analogue)"]
    assert heads[-1] == "## Errata of the paper" and "## Speed sweep" in heads
    assert "![" not in text  # no figures asked, no figure lines
    assert text.endswith(RR.ERRATA + "\n")


@pytest.mark.slow
def test_half_car_report_quick(tmp_path):
    """python -m tmdopt.reproduce --half-car --quick writes the half-car report; its numbers are those of
    half_car.json, and the tuned design at 20 m/s is feasible and better than passive."""
    import json

    from tmdopt.cli.reproduce import main

    out = tmp_path / "new"  # not there yet (its parent is): made, as the full reproduction's writer does
    assert main(["--half-car", "--quick", "--out", str(out)]) == 0
    j = json.loads((out / "half_car.json").read_text())
    md = (out / "HALF_CAR.md").read_text()
    at20 = j["at_20"]
    assert at20["status"] == "converged, feasible" and at20["seat_acc_rms"] < at20["passive_seat_acc_rms"]
    assert f"{at20['s_tmd']:+.3f}" in md and "-0.00 %" not in md
    assert [r["speed"] for r in j["speed_sweep"]] == [10.0, 20.0]
    b = j["baselines"]["retune"]
    assert b["feasible"] and b["metrics"]["seat_acc_rms"] < at20["passive_seat_acc_rms"]
    assert f"| {b['label']} (retune) | {b['metrics']['seat_acc_rms']:.4f} (" in md


@pytest.mark.slow
def test_identification_coverage_study_quick(tmp_path):
    """python -m tmdopt.reproduce --identification --quick: four 40-second logs per route, fitted in one batch. Each true value
    lies in its interval in most of them (intervals ten times too narrow would hold it in almost none); the committed
    study (results/IDENTIFICATION.md) is what its JSON says."""
    import json

    from tmdopt.cli.reproduce import main
    from tmdopt.reproduce.identification import coverage_markdown

    assert main(["--identification", "--quick", "--out", str(tmp_path)]) == 0
    d = json.loads((tmp_path / "identification_coverage.json").read_text())
    assert d["config"]["logs"] == 4 and d["converged"] == 1.0
    road = d["measured_road"]
    assert road["logs"] == 4 and road["converged"] == 1.0
    for rows, names in ((d["parameters"], ("ks", "cb", "kt", "mw", "gd0", "waviness")),
                        (road["parameters"], ("ks", "cb", "kt", "mw", "gd0", "waviness", "noise_body_acc",
                                              "noise_wheel_acc", "road_q"))):
        for name in names:
            assert rows[name]["coverage"] >= 0.5 and rows[name]["z_sd"] < 3.0, (name, rows[name])
    with open(os.path.join(RESULTS, "identification_coverage.json")) as f:
        committed = json.load(f)
    with open(os.path.join(RESULTS, "IDENTIFICATION.md"), encoding="utf-8") as f:
        assert f.read() == coverage_markdown(committed)
    assert committed["logs"] >= 50 and committed["measured_road"]["logs"] >= 50

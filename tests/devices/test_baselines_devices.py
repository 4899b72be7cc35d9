"""`python -m tmdopt.optimize --baselines all`: every device and the LQ limit in one table and JSON, with the
share of the LQ limit's improvement; the figures are written."""

import json
import subprocess
import sys

import numpy as np
import pytest

import tmdopt
from tmdopt.devices.baselines import baseline_names, parse_baselines, share_of_limit


def test_share_of_limit():
    assert share_of_limit(2.0, 1.5, 1.0) == 0.5
    assert share_of_limit(2.0, 2.0, 1.0) == 0.0
    assert np.isnan(share_of_limit(2.0, 1.0, 2.5))  # a "limit" worse than passive: no share
    names = baseline_names(tmdopt.QuarterCar.paper())
    assert names == ("rigid", "ks", "ks_cb", "tmd_retune", "isd", "isd_series", "tmdi", "skyhook", "lq", "lq_mass")
    assert parse_baselines("all") == names
    assert baseline_names(tmdopt.HalfCar.example()) == ("retune", "tmd_retune", "isd", "isd_series", "tmdi", "skyhook", "lq",
                                                        "lq_mass")


# The command as a user runs it (a fresh process, compile cache on): notebook 07 computes the same
# baselines at the same settings, and runs after it in the same worker, so it reads these programs back.
@pytest.mark.slow
@pytest.mark.xdist_group("quarter-car-baselines")
def test_cli_all_baselines(tmp_path):
    path = tmp_path / "out.json"
    plot, ride = tmp_path / "tr.png", tmp_path / "ride.png"
    p = subprocess.run([sys.executable, "-m", "tmdopt.optimize", "--starts", "4", "--baselines", "all", "--json", str(path),
                        "--plot", str(plot), "--ride-plot", str(ride)], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    text = p.stdout
    assert "share of LQ limit (%)" in text and "LQ limit" in text and "ISD" in text and "skyhook" in text
    out = json.loads(path.read_text())
    b = out["baselines"]
    assert list(b) == list(baseline_names(tmdopt.QuarterCar.paper()))
    lq = b["lq"]
    assert lq["feasible"] and lq["tuned"] == ["q_sws", "q_dtl"] and np.shape(lq["gain"]) == (1, 4)
    assert lq["share_of_lq_improvement"] == pytest.approx(1.0)
    shares = out["share_of_lq_improvement"]
    assert shares["LQ limit"] == pytest.approx(1.0) and shares["passive"] == 0.0
    p = out["passive"]["metrics"]["acc_rms"]
    assert shares["ISD"] == pytest.approx((p - b["isd"]["metrics"]["acc_rms"]) / (p - lq["metrics"]["acc_rms"]), rel=1e-12)
    # the ISD contains the K_s/C_b retune; every passive device between body and wheel stays below the limit
    assert b["isd"]["metrics"]["acc_rms"] <= b["ks_cb"]["metrics"]["acc_rms"] * (1 + 1e-7)
    for k in ("isd", "ks_cb", "ks"):
        assert b[k]["metrics"]["acc_rms"] >= lq["metrics"]["acc_rms"] * (1 - 1e-9)
    # with the TMD's mass on the body the LQ limit bounds the TMD + retune
    assert b["tmd_retune"]["metrics"]["acc_rms"] >= b["lq_mass"]["metrics"]["acc_rms"] * (1 - 1e-9)
    assert plot.stat().st_size > 1000 and ride.stat().st_size > 1000


@pytest.mark.slow
def test_the_baselines_take_the_mass_of_the_result_they_are_held_against():
    """With a result, mu comes from its TMD (every row carries the same mass); a contradicting mu is refused."""
    car = tmdopt.QuarterCar.paper()
    r = tmdopt.optimize(0.1, car, starts=2)
    b = tmdopt.baselines(car=car, result=r, which="tmd_retune", starts=2)
    assert b["tmd_retune"].design.tmd.m == pytest.approx(0.1 * car.mb, rel=1e-12)
    with pytest.raises(ValueError, match="contradicts the result's TMD"):
        tmdopt.baselines(0.2, car, result=r, which="rigid")

"""``python -m tmdopt.validate``: Warburton's H2 rule and the exact H-infinity optimum recovered.

The exact H-infinity optimum of an undamped primary under force has a closed form
(O. Nishihara, T. Asami, J. Vib. Acoust. 124 (2002) 576-582), independent of Den Hartog's
fixed-point approximation; the learned optimum must match it, and beat Den Hartog's peak.
"""

import json
import math

import numpy as np
import pytest

from tmdopt import den_hartog, warburton_h2_force
from tmdopt.cli.validate import main
from tmdopt.reproduce.validate import VALIDATION_MUS, exact_peak


def nishihara_asami(mu):
    f = 2 / (1 + mu) * math.sqrt(2 * (16 + 23 * mu + 9 * mu**2 + 2 * (2 + mu) * math.sqrt(4 + 3 * mu))
                                 / (3 * (64 + 80 * mu + 27 * mu**2)))
    z = 0.25 * math.sqrt((8 + 9 * mu - 4 * math.sqrt(4 + 3 * mu)) / (1 + mu))
    return f, z


def brute_peak(mu, f, z):
    """Peak of |X/(F/k)| on a fine grid from the closed-form receptance (independent of tmdopt)."""
    w = np.linspace(0.3, 2.0, 400001)
    k, c = mu * f**2, 2 * z * math.sqrt(mu * f**2 * mu)
    num = k - mu * w**2 + 1j * c * w
    den = (1 - w**2) * num - mu * w**2 * (k + 1j * c * w)
    return float(np.max(np.abs(num / den)))


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("val") / "v.json")
    assert main(["--json", path]) == 0
    with open(path) as fh:
        return json.load(fh)["cases"]


@pytest.mark.slow  # the cases fixture runs the whole validation (several optimizer compiles)
def test_json_layout(cases):
    rules = {(c["rule"], c["mu"]) for c in cases}
    assert rules == {(r, m) for r in ("warburton_h2_force_displacement", "den_hartog_hinf_force_displacement") for m in VALIDATION_MUS}
    for c in cases:
        assert set(c) >= {"rule", "mu", "closed_form", "learned", "rel_err"}
        for k in ("closed_form", "learned", "rel_err"):
            assert set(c[k]) == {"f", "zeta"}


@pytest.mark.slow
def test_warburton_recovered_to_1e6(cases):
    for c in (c for c in cases if c["rule"].startswith("warburton")):
        f0, z0 = (float(x) for x in warburton_h2_force(c["mu"]))
        assert c["converged"]
        assert c["learned"]["f"] == pytest.approx(f0, rel=1e-6)
        assert c["learned"]["zeta"] == pytest.approx(z0, rel=1e-6)
        assert c["rel_err"]["f"] <= 1e-6 and c["rel_err"]["zeta"] <= 1e-6


@pytest.mark.slow
def test_exact_hinf_matches_closed_form_and_beats_den_hartog(cases):
    for c in (c for c in cases if c["rule"].startswith("den_hartog")):
        mu = c["mu"]
        f, z = nishihara_asami(mu)
        assert c["converged"] and c["feasible"]
        assert c["learned"]["f"] == pytest.approx(f, rel=1e-6)
        assert c["learned"]["zeta"] == pytest.approx(z, rel=1e-6)
        f0, z0 = (float(x) for x in den_hartog(mu))
        assert c["closed_form"] == {"f": pytest.approx(f0, rel=1e-12), "zeta": pytest.approx(z0, rel=1e-12)}
        # Den Hartog is close but not optimal: its peak is higher, by less than 0.1 %
        p_dh, p_opt = brute_peak(mu, f0, z0), brute_peak(mu, c["learned"]["f"], c["learned"]["zeta"])
        assert p_opt < p_dh < p_opt * 1.001
        assert c["peak"]["learned"] == pytest.approx(p_opt, rel=1e-7)
        assert c["peak"]["closed_form"] == pytest.approx(p_dh, rel=1e-7)


def test_exact_peak_vs_brute_force():
    for mu, f, z in [(0.05, 0.95, 0.12), (0.2, 0.8, 0.3), (0.1, 1.0, 0.05)]:
        assert exact_peak(mu, f, z) == pytest.approx(brute_peak(mu, f, z), rel=1e-7)


def test_bad_json_path_exit_2(capsys):
    assert main(["--json", "/nonexistent-dir/v.json"]) == 2
    assert "--json" in capsys.readouterr().err


@pytest.mark.parametrize("path", ["/nonexistent-dir/v.json", "/etc/passwd/v.json", "{tmp}"])
def test_bad_json_path_exit_2_before_work(path, tmp_path, capsys, monkeypatch):
    import tmdopt.cli.validate as V

    def no_work(*a, **k):
        raise AssertionError("validate computed before checking --json")

    monkeypatch.setattr(V, "run", no_work)
    assert main(["--json", path.format(tmp=tmp_path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith("python -m tmdopt.validate: error: --json: ") and "Traceback" not in err

"""Vehicle files (tmdopt.files.vehicles) and the CLIs' --car / --set, against an independent scipy model."""

import argparse
import json
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import tmdopt
from tmdopt.cli.common import add_road_options, add_vehicle_options, run_with_vehicle
from tmdopt.files.vehicles import apply_overrides, load_vehicle, parse_vehicle, vehicle_json, vehicle_names
import tmdopt.models.plant
import tmdopt.models.quarter_car

from reference import GOLDEN, MS, golden_toml  # noqa: E402  (ASTM E1926 Golden Car, 250 kg)
CLASS_GD0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6, "F": 16384e-6, "G": 65536e-6, "H": 262144e-6}


def scipy_passive_rms(c: dict, gd0: float, speed: float):
    """Quarter car (relative coordinates, road-velocity input) written out by hand; variance by scipy's
    Lyapunov solver with the white road velocity of intensity 2 pi^2 Gd(n0) n0^2 V (one-sided 4 pi^2 Gd n0^2 V)."""
    mb, mw, ks, cb, kt, ct = (c[k] for k in ("mb", "mw", "ks", "cb", "kt", "ct"))
    # x = [xb - x0, xw - x0, vb, vw], u = x0'
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-ks / mb, ks / mb, -cb / mb, cb / mb],
                  [ks / mw, -(ks + kt) / mw, cb / mw, -(cb + ct) / mw]])
    B = np.array([[-1.0], [-1.0], [0.0], [ct / mw]])
    C = np.array([A[2], [1, -1, 0, 0], [0, kt, 0, 0]])  # body acc, SWS, tire spring force
    q = 2 * np.pi**2 * gd0 * 0.1**2 * speed
    P = scipy.linalg.solve_continuous_lyapunov(A, -q * B @ B.T)
    return np.sqrt(np.diag(C @ P @ C.T))


def test_named_vehicles_are_shipped():
    assert {"paper_car", "golden_car", "heavy_truck"} <= set(vehicle_names())
    assert load_vehicle("paper_car").car == tmdopt.QuarterCar.paper()
    assert load_vehicle(None).car == tmdopt.QuarterCar.paper()
    truck = load_vehicle("heavy_truck")
    assert float(truck.car.ct) > 0


@settings(deadline=None, max_examples=40)
@given(cls=st.sampled_from(sorted(CLASS_GD0)), speed=st.floats(1.0, 60.0))
def test_golden_car_by_name_and_file_match_scipy(tmp_path_factory, cls, speed):
    tmp = tmp_path_factory.mktemp("golden")
    ref = scipy_passive_rms(GOLDEN, CLASS_GD0[cls], speed)
    road = tmdopt.ISO8608(cls, speed)
    for car in (load_vehicle("golden_car").car, load_vehicle(golden_toml(tmp)).car):
        m = tmdopt.metrics_of(car, None, road)
        got = np.array([m["acc"], m["sws"], m["dtl"]])
        np.testing.assert_allclose(got, ref, rtol=1e-9)


@settings(deadline=None, max_examples=20)
@given(cls=st.sampled_from(sorted(CLASS_GD0)), speed=st.floats(1.0, 60.0), ct=st.floats(10.0, 5000.0))
def test_tire_damping_matches_scipy(cls, speed, ct):
    v = load_vehicle("heavy_truck", [f"car.ct={ct!r}"])
    c = {k: float(x) for k, x in v.car._asdict().items()}
    m = tmdopt.metrics_of(v.car, None, tmdopt.ISO8608(cls, speed))
    np.testing.assert_allclose([m["acc"], m["sws"], m["dtl"]], scipy_passive_rms(c, CLASS_GD0[cls], speed), rtol=1e-9)


def test_json_file_and_sections(tmp_path):
    p = tmp_path / "bus.json"
    p.write_text(json.dumps({"car": GOLDEN, "tmd": {"m": 25.0, "k": 900.0}, "road": {"gd0": 300e-6, "speed": 15},
                             "study": {"tune": "ks,k_tmd", "objective": {"acc": 1, "sws": 0.5},
                                       "constraints": ["sws<=1.1*passive"], "bounds": {"ks": [5000, 50000]},
                                       "starts": 4, "seed": 2}}))
    v = load_vehicle(str(p))
    assert v.name == "bus" and v.tmd == {"mu": 0.1, "k": 900.0}
    assert v.road == {"gd0": 300e-6, "speed": 15.0}
    assert v.study["tune"] == ("k_tmd", "ks") and v.study["bounds"] == {"ks": (5000.0, 50000.0)}
    j = vehicle_json(v)
    json.dumps(j)
    assert j["car"]["kt"] == 653.0 * MS and j["study"]["tune"] == ["k_tmd", "ks"]


@pytest.mark.parametrize("extra, where, words", [
    ("foo = 1\n", ":10:", ["car.foo", "unknown key"]),
    ("[tmd]\nmu = -0.1\n", ":11:", ["tmd.mu", "> 0"]),
    ("[tmd]\nmu = 0.1\nm = 3.0\n", ":12:", ["tmd.m", "not both"]),
    ("[road]\nclass = \"Z\"\n", ":11:", ["road.class", "A-H"]),
    ("[study]\ntune = \"k_tmd,zz\"\n", ":11:", ["study.tune", "zz"]),
    ("[study]\nstarts = 2.5\n", ":11:", ["study.starts", "integer"]),
    ("[study]\nconstraints = [\"sws<<1\"]\n", ":11:", ["study.constraints"]),
    ("[extra]\na = 1\n", ":10:", ["extra", "unknown key"]),
    ("[car\n", ":10:", ["not valid TOML"]),
    ("[study]\nbounds = {ks = [2.0, 1.0]}\n", ":11:", ["study.bounds.ks", "hi > lo"]),
    ("[study]\nbounds = {zz = [1.0, 2.0]}\n", ":11:", ["study.bounds.zz", "k_tmd"]),
])
def test_bad_files_name_file_line_and_key(tmp_path, extra, where, words):
    path = golden_toml(tmp_path, extra)
    with pytest.raises(ValueError) as e:
        load_vehicle(path)
    msg = str(e.value)
    assert msg.startswith(path + where), msg
    for w in words:
        assert w in msg


@pytest.mark.parametrize("text, words", [
    ('[car]\nmb = 300.0\nmw = 40.0\nks = "soft"\ncb = 1.0\nkt = 1e5\n', [":4:", "car.ks", "number"]),
    ('[car]\nmb = 300.0\nmw = 40.0\nks = 2e4\nkt = 1e5\n', [":1:", "missing key car.cb"]),
    ('[car]\nmb = 0\nmw = 40.0\nks = 2e4\ncb = 1.0\nkt = 1e5\n', [":2:", "car.mb", "> 0"]),
    ('[car]\nmb = 300.0\nmw = 40.0\nks = 2e4\ncb = 1.0\nkt = 1e5\nct = -1\n', [":7:", "car.ct", ">= 0"]),
    ('[car]\nmb = true\nmw = 40.0\nks = 2e4\ncb = 1.0\nkt = 1e5\n', [":2:", "car.mb", "number"]),
    ('name = "x"\n', ["missing section [car]"]),
])
def test_missing_wrong_type_nonphysical(tmp_path, text, words):
    p = tmp_path / "car.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as e:
        load_vehicle(str(p))
    for w in words:
        assert w in str(e.value), str(e.value)


def test_json_syntax_error_has_line(tmp_path):
    p = tmp_path / "car.json"
    p.write_text('{\n "car": {\n  "mb": 300,\n  "mw": \n }\n}\n')
    with pytest.raises(ValueError, match=r"car\.json:5: not valid JSON"):
        load_vehicle(str(p))


def test_unknown_name_and_extension(tmp_path):
    with pytest.raises(ValueError, match="no such vehicle file, and not a named vehicle"):
        load_vehicle("no_such_car")
    p = tmp_path / "car.yaml"
    p.write_text("x")
    with pytest.raises(ValueError, match=".toml or .json"):
        load_vehicle(str(p))


def test_overrides():
    v = load_vehicle("golden_car", ["car.ks=30000", "tmd.m=50", "road.class=d", 'study.tune=["ks"]'])
    assert float(v.car.ks) == 30000.0 and v.tmd == {"mu": 0.2} and v.road == {"class": "D"}
    assert v.study["tune"] == ("ks",) and v.overrides[0] == "car.ks=30000"
    assert load_vehicle("golden_car", ["tmd.mu=0.1", "tmd.m=25"]).tmd == {"mu": 0.1}  # the last one wins
    for bad, words in (("car.ks=-1", "car.ks"), ("car.zz=1", "unknown key car.zz"), ("ks=1", "SECTION.KEY=VALUE"),
                       ("name.x=1", "unknown section")):
        with pytest.raises(ValueError, match="--set") as e:
            load_vehicle("golden_car", [bad])
        assert words in str(e.value)
    d = apply_overrides({"car": dict(GOLDEN)}, ["car.ct=5"])
    assert parse_vehicle(d).car.ct == 5.0


def _capture(argv):
    ap = argparse.ArgumentParser(prog="python -m tmdopt.test")
    add_vehicle_options(ap)
    add_road_options(ap)
    ap.add_argument("--mu", type=float, default=0.2)
    ap.add_argument("--starts", type=int, default=64)
    ap.add_argument("--constraint", action="append", default=None)
    seen = {}

    def body(args):
        seen.update(vars(args))
        return 0

    return run_with_vehicle("python -m tmdopt.test", ap, body, argv), seen


def test_file_study_becomes_defaults_and_command_line_wins(tmp_path):
    path = golden_toml(tmp_path, '[tmd]\nmu = 0.05\n[road]\ngd0 = 300e-6\nspeed = 12.0\n'
                                  '[study]\nstarts = 4\nconstraints = []\n')
    rc, a = _capture(["--car", path])
    assert rc == 0 and a["mu"] == 0.05 and a["starts"] == 4 and a["speed"] == 12.0 and a["gd0"] == 300e-6
    assert a["constraint"] == ["none"] and a["vehicle"].name == "golden_file"
    rc, a = _capture(["--car", path, "--starts", "64", "--mu", "0.2", "--road-class", "D", "--set", "car.kt=1e6"])
    assert rc == 0 and a["mu"] == 0.2 and a["starts"] == 64 and a["gd0"] is None and a["road_class"] == "D"
    assert float(a["vehicle"].car.kt) == 1e6
    rc, a = _capture(["--car", path, "--constraint", "dtl<=passive"])  # replaces the file's list, not appended to it
    assert rc == 0 and a["constraint"] == ["dtl<=passive"]


def test_cli_bad_vehicle_exit_2_one_line(tmp_path, capsys):
    path = golden_toml(tmp_path, "[car2]\n")
    rc, _ = _capture(["--car", path])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and path in err[0] and "car2" in err[0] and "Traceback" not in err[0]
    rc, _ = _capture(["--car", "golden_car", "--set", "car.mw=0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "car.mw" in err[0]


def test_optimize_cli_rejects_bad_vehicle_before_work(tmp_path, capsys):
    from tmdopt.cli.optimize import main

    assert main(["--car", golden_toml(tmp_path, "[tmd]\nmu = 20\n")]) == 2
    assert "tmd.mu" in capsys.readouterr().err


@pytest.mark.slow
def test_optimize_cli_echoes_vehicle(tmp_path, capsys):
    from tmdopt.cli.optimize import main

    out = tmp_path / "o.json"
    study = ('[tmd]\nmu = 0.1\n[study]\nstarts = 2\nconstraints = ["sws<=1.05*passive"]\n'
             'bounds = {c_tmd = [10.0, 5000.0]}\n[road]\nclass = "D"\nspeed = 15.0\n')
    path = golden_toml(tmp_path, study)
    assert main(["--car", path, "--set", "car.ks=20000", "--json", str(out)]) == 0
    j = json.loads(out.read_text())
    assert j["config"]["vehicle"]["name"] == "golden_file" and j["config"]["vehicle"]["car"]["ks"] == 20000.0
    assert j["config"]["car"]["mb"] == MS and j["config"]["vehicle"]["overrides"] == ["car.ks=20000"]
    c = j["config"]  # the file's study, as if given on the command line
    assert c["mu"] == 0.1 and c["starts"] == 2 and c["constraints"] == ["sws<=1.05*passive"]
    assert c["bounds"]["c_tmd"] == [10.0, 5000.0] and c["road_class"] == "D" and c["speed"] == 15.0
    passive = scipy_passive_rms(dict(GOLDEN, ks=20000.0), 1024e-6, 15.0)
    np.testing.assert_allclose(j["passive"]["metrics"]["acc_rms"], passive[0], rtol=1e-9)
    assert "golden_file" in capsys.readouterr().out


@pytest.mark.slow
def test_main_table_takes_a_vehicle(capsys):
    from tmdopt.cli.table import main

    assert main(["--car", "heavy_truck", "--waviness", "2.5"]) == 0
    out = capsys.readouterr().out
    assert "heavy_truck" in out and "w = 2.5" in out


def _quad_rms(ss, road, band):
    """Band-limited RMS by scipy's adaptive quadrature of |H|^2 G(f) (independent of tmdopt's fixed grid)."""
    import math

    from scipy.integrate import quad

    A, B, C, D = (np.asarray(x) for x in ss)

    def integrand(lf, i):
        f = math.exp(lf)
        s = 2j * math.pi * f
        H = (C[i] @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B[:, 0]) + D[i, 0]) * s
        return abs(H) ** 2 * road.gd0 * (f / road.speed / road.n0) ** (-road.waviness) / road.speed * f

    lo, hi = math.log(band[0]), math.log(band[1])
    return np.array([math.sqrt(quad(integrand, lo, hi, args=(i,), limit=400, epsrel=1e-11)[0]) for i in range(C.shape[0])])


@pytest.mark.slow  # scipy's adaptive quadrature is the slow part; test_problem keeps a fast spectral check
@settings(deadline=None, max_examples=8)
@given(name=st.sampled_from(["golden_car", "heavy_truck"]), w=st.floats(1.8, 3.0), speed=st.floats(8.0, 35.0))
def test_any_waviness_on_named_vehicles_vs_adaptive_quadrature(name, w, speed):
    """The tuning problem's spectral excitation (fitted roads have w != 2): measured <= 1.1e-7 here."""
    assume(w != 2.0)  # w = 2 is the exact H2 over all frequencies, not the band-limited RMS
    car = load_vehicle(name).car
    tmd = tmdopt.paper_tmd(0.1, car)
    road = tmdopt.RoadPSD(300e-6, speed, w)
    got = tmdopt.metrics_of(car, tmd, road)
    want = _quad_rms(tmdopt.models.quarter_car.quarter_car_state_space(car, tmd), road, tmdopt.models.plant.spectral_band(road))
    np.testing.assert_allclose([got[m] for m in ("acc", "sws", "dtl", "stroke")], want, rtol=1e-6)


def test_a_files_study_starts_over_the_limit_is_named_in_the_file(tmp_path, capsys):
    """[study] starts above MAX_STARTS: exit 2 naming the file, its line and study.starts (not --starts)."""
    from tmdopt.cli.optimize import main
    from tmdopt.tuning.starts import MAX_STARTS

    f = tmp_path / "big.toml"
    f.write_text('name = "big"\n[car]\nmb = 300.0\nmw = 40.0\nks = 20000.0\ncb = 1500.0\nkt = 200000.0\nct = 0.0\n'
                 f'[study]\nstarts = {MAX_STARTS + 1}\n')
    assert main(["--car", str(f)]) == 2
    err = capsys.readouterr().err
    assert "big.toml:10" in err and "study.starts" in err and "--starts" not in err and err.count("\n") == 1, err


def test_the_docs_reference_every_vehicle_file_key_and_their_example_loads(tmp_path):
    """docs/vehicles-and-roads.md: the reference table names every key the reader accepts, and its full
    half-car example is a valid file (the example half car)."""
    import pathlib
    import re

    from tmdopt.files.vehicles import SCHEMA_KEYS

    text = (pathlib.Path(__file__).parents[2] / "docs" / "vehicles-and-roads.md").read_text()
    table = text[text.index("### Every section and key"):text.index("A full half-car file")]
    for section, keys in SCHEMA_KEYS.items():
        for k in keys:
            if section == "":
                if k in ("car", "half_car", "full_car", "tmd", "road", "study", "identified"):
                    continue
                assert f"`{k}`" in table, k
            else:
                assert re.search(rf"`{section}\.{k}`|`{section}\.[a-z_]+`, `{k}`|, `{k}`", table), f"{section}.{k}"
    example = text[text.index("A full half-car file"):]
    toml = example[example.index("```toml") + len("```toml"):example.index("```", example.index("```toml") + 3)]
    f = tmp_path / "bus.toml"
    f.write_text(toml)
    v = tmdopt.load_vehicle(str(f))
    assert v.half_car == tmdopt.HalfCar.example() and v.tmd["mu"] == 0.1


def test_a_full_car_section_loads_checks_and_ships(tmp_path):
    """[full_car]: the shipped sedan loads as a FullCar (its quarter car the front-left corner's); optional keys
    default as FullCar's; a bad value or a seat off the body names the file and the key."""
    v = tmdopt.load_vehicle("sedan")
    fc = v.full_car
    assert isinstance(fc, tmdopt.models.full_car.FullCar) and fc.ix == 520.0 and fc.arb_front == 15000.0
    assert v.car.mb == pytest.approx(fc.mb * fc.b / (fc.a + fc.b) / 2) and v.car.ks == fc.ks_front
    from tmdopt.files.vehicles import vehicle_car
    assert vehicle_car(v, tmdopt.models.full_car.FullCar) is fc
    base = "\n".join(f"{k} = {float(getattr(fc, k))!r}" for k in ("mb", "iy", "ix", "a", "b", "track_front", "track_rear",
                                                                  "ks_front", "ks_rear", "cb_front", "cb_rear", "mw_front",
                                                                  "mw_rear", "kt_front", "kt_rear"))
    f = tmp_path / "fc.toml"
    f.write_text("[full_car]\n" + base + "\n")
    got = tmdopt.load_vehicle(str(f)).full_car
    assert got.arb_rear == tmdopt.models.full_car.FullCar().arb_rear and got.y_seat == tmdopt.models.full_car.FullCar().y_seat
    f.write_text("[full_car]\n" + base.replace("ix = 520.0", "ix = -1.0") + "\n")
    with pytest.raises(ValueError, match=r"fc.toml:4: full_car.ix: must be finite and > 0, got -1.0"):
        tmdopt.load_vehicle(str(f))
    f.write_text("[full_car]\n" + base + "\ny_seat = 3.0\n")
    with pytest.raises(ValueError, match=r"fc.toml.*full_car.*seat at .* outside the body's footprint"):
        tmdopt.load_vehicle(str(f))


_FAMILY_CARS = {"car": tmdopt.QuarterCar.paper(), "half_car": tmdopt.HalfCar.example(), "full_car": tmdopt.FullCar.example()}


@settings(max_examples=10)
@given(section=st.sampled_from(sorted(_FAMILY_CARS)), scale=st.floats(0.5, 2.0), speed=st.floats(1.0, 40.0),
       se=st.lists(st.floats(1e-4, 1.0), min_size=2, max_size=2), r=st.floats(-0.99, 0.99))
def test_a_written_vehicle_file_reads_back_exactly(tmp_path_factory, section, scale, speed, se, r):
    """vehicle_file_text of any family's car, a road and an [identified] section: load_vehicle reads every value
    back bit for bit (floats as repr), the section by its family."""
    from tmdopt.files.vehicles import Identified
    from tmdopt.files.write import vehicle_file_text, write_vehicle_file

    base = _FAMILY_CARS[section]
    k = "ks" if section == "car" else "ks_front"
    car = base._replace(mb=float(base.mb) * scale, **{k: float(getattr(base, k)) / 3.0})  # values with long reprs
    names = ("mb", k)
    ident = Identified("drive.csv", section, names, (se[0], math.inf), ((1.0, r), (r, 1.0)), (True, False))
    road = tmdopt.RoadPSD(64e-6 / 7.0, speed, 2.1)
    path = tmp_path_factory.mktemp("w") / "fitted.toml"
    write_vehicle_file(str(path), vehicle_file_text("fitted", car, road=road, identified=ident, comments={"mb": "a note"}))
    v = load_vehicle(str(path))
    got = {"car": v.car, "half_car": v.half_car, "full_car": v.full_car}[section]
    assert got == car and v.identified == ident
    assert (v.road["gd0"], v.road["waviness"], v.road["speed"]) == (road.gd0, road.waviness, road.speed)


@pytest.mark.parametrize("section, words", [
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [0.1, 0.2]\ncorrelation = [[1.0]]\nidentifiable = [true]',
     "identified.se_log: must be a list of 1"),
    ('log = "d.csv"\nsection = "half_car"\nparameters = ["ks"]\nse_log = [0.1]\ncorrelation = [[1.0]]\nidentifiable = [true]',
     "identified.section"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["kx"]\nse_log = [0.1]\ncorrelation = [[1.0]]\nidentifiable = [true]',
     "identified.parameters"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [-0.1]\ncorrelation = [[1.0]]\nidentifiable = [true]',
     "identified.se_log: must be finite and > 0"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [0.1]\ncorrelation = [1.0]\nidentifiable = [true]',
     "identified.correlation"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [0.1]\ncorrelation = [[1.0]]\nidentifiable = [1]',
     "identified.identifiable"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [0.1]\ncorrelation = [[1.0]]', "missing key identified.identifiable"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks", "cb"]\nse_log = [0.1, 0.2]\n'
     'correlation = [[1.0, 0.5], [0.4, 1.0]]\nidentifiable = [true, true]', "identified.correlation: must be symmetric"),
    ('log = "d.csv"\nsection = "car"\nparameters = ["ks"]\nse_log = [0.1]\ncorrelation = [[nan]]\n'
     'identifiable = [true]', "identified.correlation: must be symmetric"),
])
def test_a_bad_identified_section_is_named(tmp_path, section, words):
    f = tmp_path / "v.toml"
    f.write_text("[car]\nmb = 300.0\nmw = 40.0\nks = 20000.0\ncb = 1500.0\nkt = 2e5\n\n[identified]\n" + section + "\n")
    with pytest.raises(ValueError, match=words.replace(".", r"\.").replace("[", r"\[")):
        load_vehicle(str(f))

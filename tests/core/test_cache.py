"""The persistent compilation cache (tmdopt.core.compile_cache).

Fast tests: the folder rule, the environment switch, and the verified entry format (a
truncated, garbled or foreign entry is a miss). Slow tests (subprocesses): a cached second
run of ``python -m tmdopt.optimize`` prints exactly what a cold run prints and compiles
nothing new; with every entry corrupted it still prints the same, rewrites the entries, and
does not crash; two processes sharing an empty folder; ``TMDOPT_CACHE=0`` writes nothing.
"""

import os
import pathlib
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np
import pytest

from tmdopt.core import compile_cache as cc
import tmdopt.models.half_car_devices


def test_folder_is_keyed_by_versions_and_machine(monkeypatch, tmp_path):
    import tmdopt

    monkeypatch.delenv(cc.CACHE_DIR_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.cache_root() == str(tmp_path / "xdg" / "tmdopt")
    monkeypatch.setenv(cc.CACHE_DIR_ENV, str(tmp_path / "mine"))
    assert cc.cache_root() == str(tmp_path / "mine")
    name = os.path.basename(cc.cache_dir())
    assert os.path.dirname(cc.cache_dir()) == str(tmp_path / "mine")
    for part in (f"jax-{jax.__version__}", f"jaxlib-{jaxlib.__version__}", f"tmdopt-{tmdopt.__version__}"):
        assert part in name


@pytest.mark.parametrize("value, expected", [("", None), ("1", True), ("on", True), ("TRUE", True), ("0", False),
                                             ("off", False), ("no", False)])
def test_setting(monkeypatch, value, expected):
    monkeypatch.setenv(cc.CACHE_ENV, value)
    assert cc.cache_setting() is expected


def test_bad_setting_names_the_variable(monkeypatch):
    monkeypatch.setenv(cc.CACHE_ENV, "maybe")
    with pytest.raises(ValueError, match="TMDOPT_CACHE.*'maybe'"):
        cc.cache_setting()
    with pytest.raises(ValueError, match="TMDOPT_CACHE"):
        cc.enable_compile_cache()
    assert cc.enable_from_env() is None  # importing tmdopt never fails on it


def test_off_means_off(monkeypatch, tmp_path):
    monkeypatch.setenv(cc.CACHE_ENV, "0")
    assert cc.enable_compile_cache(str(tmp_path / "c")) is None
    assert not (tmp_path / "c").exists()


def test_entries_round_trip_and_reject_bad_ones(tmp_path):
    c = cc.VerifiedFileCache(str(tmp_path / "c"))
    assert (tmp_path / "c").is_dir() and (os.stat(tmp_path / "c").st_mode & 0o777) == 0o700
    payload = os.urandom(5000)
    assert c.get("k1") is None
    c.put("k1", payload)
    assert c.get("k1") == payload
    assert [p.name for p in (tmp_path / "c").iterdir()] == ["k1" + cc.CACHE_SUFFIX]  # no temporary file left
    before = cc.cache_info()["rejected"]
    # foreign: another key's valid entry copied over
    c.put("k2", b"other executable")
    shutil.copy(c.file("k2"), c.file("k1"))
    assert c.get("k1") is None
    # garbled: one byte flipped in the executable, in the digest, in the magic
    for pos in (-1, len(cc.CACHE_MAGIC) + 3, 0):
        c.put("k1", payload)
        data = bytearray(c.file("k1").read_bytes())
        data[pos] ^= 0x40
        c.file("k1").write_bytes(bytes(data))
        assert c.get("k1") is None
    # truncated, empty, and a plain (unverified) JAX entry under our name
    for data in (c.file("k2").read_bytes()[:-3], b"", cc.CACHE_MAGIC, b"\x00\x00\x00\x01" + payload):
        c.file("k1").write_bytes(data)
        assert c.get("k1") is None
    assert cc.cache_info()["rejected"] - before == 1 + 3 + 4
    c.put("k1", payload)  # a miss is followed by a put: the entry is healed
    assert c.get("k1") == payload
    c.clear()
    assert list((tmp_path / "c").iterdir()) == []


# ------------------------------------------------------------------ whole programs (cached_executable)


def _program():
    traced = []

    def fn(x, data):
        traced.append(1)  # runs only while JAX traces fn
        return {"y": jnp.sin(x) * data["a"] + jnp.cumsum(x), "n": jnp.sum(x > 0)}

    return fn, traced


def test_whole_program_is_stored_loaded_untraced_and_verified(tmp_path):
    fn, traced = _program()
    x, data = jnp.linspace(-1.0, 2.0, 7), {"a": jnp.asarray(3.0)}
    ref_fn, _ = _program()  # the reference: its own function (JAX caches traces per function)
    want = jax.jit(ref_fn)(x, data)
    cc.forget_executables()
    exe = cc.cached_executable(fn, "demo", "static", (x, data), path=str(tmp_path))
    assert traced == [1]
    (entry,) = [p for p in tmp_path.iterdir() if p.name.startswith(cc.EXECUTABLE_PREFIX + "demo-")]
    assert entry.name.endswith(cc.CACHE_SUFFIX) and not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    assert set(exe(x, data)) == {"y", "n"} and int(exe(x, data)["n"]) == int(want["n"])
    # values are arguments, not part of the key
    np.testing.assert_array_equal(np.asarray(exe(x, data)["y"]), np.asarray(want["y"]))
    np.testing.assert_array_equal(np.asarray(exe(x + 1.0, {"a": jnp.asarray(-2.0)})["y"]),
                                  np.asarray(jax.jit(ref_fn)(x + 1.0, {"a": jnp.asarray(-2.0)})["y"]))
    traced.clear()
    assert cc.cached_executable(fn, "demo", "static", (x, data), path=str(tmp_path)) is exe and traced == []  # in memory
    cc.forget_executables()
    loaded = cc.cached_executable(fn, "demo", "static", (x, data), path=str(tmp_path))
    assert traced == [] and loaded is not exe  # read back from the folder: no trace
    np.testing.assert_array_equal(np.asarray(loaded(x, data)["y"]), np.asarray(want["y"]))
    # another static key, shape, dtype or tree is another program
    keys = {cc.executable_key("demo", "static", (x, data)), cc.executable_key("demo", "other", (x, data)),
            cc.executable_key("demo", "static", (x[:3], data)), cc.executable_key("demo", "static", (x.astype(jnp.float32), data)),
            cc.executable_key("demo", "static", (x, {"b": data["a"]})), cc.executable_key("demo", "static", (x, data), {"a": 1})}
    assert len(keys) == 6 and None not in keys
    # a corrupt entry is a miss: compiled again (JAX keeps fn's trace), the entry rewritten, the result right
    raw = bytearray(entry.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    entry.write_bytes(bytes(raw))
    cc.forget_executables()
    before = cc.cache_info()["rejected"]
    again = cc.cached_executable(fn, "demo", "static", (x, data), path=str(tmp_path))
    assert cc.cache_info()["rejected"] == before + 1 and again is not loaded
    np.testing.assert_array_equal(np.asarray(again(x, data)["y"]), np.asarray(want["y"]))
    assert cc.VerifiedFileCache(str(tmp_path)).get(entry.name[: -len(cc.CACHE_SUFFIX)]) is not None


_LAPACK_CHILD = """
import sys, numpy as np, jax, jax.numpy as jnp
from tmdopt.core import compile_cache as cc
traced = []
def fn(a, b):
    traced.append(1)
    return jnp.linalg.solve(a, b) + jnp.linalg.eigh(a @ a.T)[0].sum()
a, b = jnp.asarray([[4.0, 1.0], [2.0, 3.0]]), jnp.asarray([1.0, 2.0])
exe = cc.cached_executable(fn, "lapack", "static", (a, b), path=sys.argv[1])
print(len(traced), repr(np.asarray(exe(a, b)).tolist()))
"""


@pytest.mark.slow  # two fresh processes
def test_lapack_programs_are_stored_and_run_in_a_fresh_process(tmp_path):
    """A program calling LAPACK kernels (custom calls) is stored with a mark; a fresh process, which has
    lowered no LAPACK call (the lowering gives the kernels their function pointers), loads it
    untraced, prepares LAPACK and runs it (without that, running it crashed the process)."""
    env = _env({})
    first, second = (subprocess.run([sys.executable, "-c", _LAPACK_CHILD, str(tmp_path)], capture_output=True,
                                    text=True, env=env, timeout=300) for _ in range(2))
    assert first.returncode == 0 and second.returncode == 0, (first.stderr + second.stderr)[-2000:]
    assert [p.name.startswith(cc.EXECUTABLE_PREFIX + "lapack-") for p in tmp_path.iterdir()] == [True]
    n1, v1 = first.stdout.split(" ", 1)
    n2, v2 = second.stdout.split(" ", 1)
    assert (n1, n2) == ("1", "0") and v1 == v2  # the second process did not trace: it loaded the entry
    a = np.array([[4.0, 1.0], [2.0, 3.0]])
    np.testing.assert_allclose(eval(v2), np.linalg.solve(a, [1.0, 2.0]) + np.linalg.eigvalsh(a @ a.T).sum(), rtol=1e-13)


def test_no_whole_program_entry_for_other_custom_calls(tmp_path):
    """A program with a custom call other than LAPACK's (here a host callback) is compiled and used
    but not stored."""
    def fn(x):
        return jax.pure_callback(np.sin, jax.ShapeDtypeStruct(x.shape, x.dtype), x) * 2.0

    x = jnp.linspace(0.0, 1.0, 5)
    exe = cc.cached_executable(fn, "callback", "static", (x,), path=str(tmp_path))
    np.testing.assert_allclose(np.asarray(exe(x)), 2.0 * np.sin(np.asarray(x)), rtol=1e-15)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(cc.EXECUTABLE_PREFIX)]


def test_whole_programs_only_where_switched_on(tmp_path):
    """The library's cache (the test session's, TMDOPT_CACHE=1) stores no whole programs: without a path,
    cached_executable gives None there; the commands switch them on (enable_for_cli)."""
    fn, _ = _program()
    x, data = jnp.ones(3), {"a": jnp.asarray(1.0)}
    if cc.cache_info()["path"] and not cc.cache_info()["whole_programs"]:
        assert cc.cached_executable(fn, "demo", "static", (x, data)) is None
    with pytest.raises(ValueError, match="whole_programs"):
        cc.enable_compile_cache(str(tmp_path), whole_programs="yes")


@pytest.mark.slow  # two fresh processes
def test_commands_store_whole_programs_the_library_does_not(tmp_path):
    code = ("import sys, tmdopt; from tmdopt.core import compile_cache as cc\n"
            "if sys.argv[1] == 'cli': cc.enable_for_cli()\n"
            "print(cc.cache_info()['path'] is not None, cc.cache_info()['whole_programs'])")
    env = _env({cc.CACHE_DIR_ENV: str(tmp_path), cc.CACHE_ENV: "1"})
    got = [subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, env=env, timeout=300)
           for mode in ("library", "cli")]
    assert [p.returncode for p in got] == [0, 0], got[0].stderr[-2000:]
    assert [p.stdout.split() for p in got] == [["True", "False"], ["True", "True"]]


def test_static_text_is_complete_or_none():
    import functools

    import tmdopt

    lq = tmdopt.models.half_car_devices.half_car_device_plant("lq")
    assert cc.static_text(lq) is not None and "tmdopt.models.half_car_devices.half_car_lq_closed_loop" in cc.static_text(lq)
    assert cc.static_text(lq) == cc.static_text(tmdopt.models.half_car_devices.half_car_device_plant("lq"))
    assert cc.static_text(lq) != cc.static_text(tmdopt.models.half_car_devices.half_car_device_plant("isd_series"))
    for bad in (lambda x: x, object(), np.zeros(3), jnp.ones(2), (1.0, lambda: 0), {"a": object()},
                functools.partial(lambda x: x, 1), tmdopt.QuarterCar(mb=np.float32(300.0)).check):
        assert cc.static_text(bad) is None, bad
    # every field counts, even one its repr would hide; types count; numbers are exact
    car = tmdopt.QuarterCar.paper()
    assert cc.static_text(car) != cc.static_text(car._replace(ks=float(np.nextafter(car.ks, np.inf))))
    assert cc.static_text((1, 1.0, True, "1")) == "tuple(int:1,float:1.0,bool:True,str:'1')"
    assert cc.static_text(tmdopt.SolverOptions()) != cc.static_text(tmdopt.SolverOptions(max_outer=3))
    assert cc.static_text(functools.partial(tmdopt.h2_metrics, method="lyapunov")).startswith("partial(global:tmdopt.")


def test_no_whole_program_for_unstable_keys_or_traced_arguments(tmp_path):
    fn, _ = _program()
    x, data = jnp.ones(3), {"a": jnp.asarray(1.0)}
    assert cc.executable_key("demo", repr(object()), (x, data)) is None  # an address is no key
    assert cc.executable_key("demo", repr(np.zeros(2000)), (x, data)) is None  # nor an elided array
    seen = []

    @jax.jit
    def outer(x):
        seen.append(cc.cached_executable(fn, "demo", "static", (x, data), path=str(tmp_path)))
        return fn(x, data)["y"]

    outer(x)
    assert seen == [None] and list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ whole commands (slow)
CMD = [sys.executable, "-m", "tmdopt.optimize", "--mu", "0.2", "--starts", "4"]


def _env(extra):
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", cc.CACHE_ENV)}
    return dict(env, **extra)


def _run(env_extra, cmd=CMD):
    env = _env(env_extra)
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)


def _entries(folder):
    return {p.name: p.stat().st_mtime_ns for p in pathlib.Path(folder).iterdir()}


@pytest.fixture(scope="module")
def cold_and_warm(tmp_path_factory):
    root = tmp_path_factory.mktemp("cache")
    env = {cc.CACHE_DIR_ENV: str(root)}
    cold = _run(env)
    assert cold.returncode == 0, cold.stderr[-2000:]
    (folder,) = [os.path.join(root, d) for d in os.listdir(root)]
    after_cold = _entries(folder)
    warm = _run(env)
    assert warm.returncode == 0, warm.stderr[-2000:]
    return env, folder, cold, warm, after_cold


@pytest.mark.slow
def test_second_run_is_bit_identical_and_compiles_nothing(cold_and_warm):
    _, folder, cold, warm, after_cold = cold_and_warm
    assert cold.stdout and warm.stdout == cold.stdout
    assert any(n.startswith(cc.EXECUTABLE_PREFIX + "solve-") and n.endswith(cc.CACHE_SUFFIX) for n in after_cold)
    assert _entries(folder) == after_cold  # every program came from the cache: nothing rewritten
    assert not [n for n in after_cold if n.startswith(".tmp-")]


@pytest.mark.slow
def test_corrupt_and_foreign_entries_are_ignored_not_trusted(cold_and_warm, tmp_path):
    _, folder, cold, _, _ = cold_and_warm
    work = tmp_path / os.path.basename(folder)  # a copy of the cold run's entries (same keys, same layout)
    shutil.copytree(folder, work)
    files = sorted(p for p in work.iterdir() if p.name.endswith(cc.CACHE_SUFFIX))
    solve = [p for p in files if p.name.startswith(cc.EXECUTABLE_PREFIX + "solve-")][0]
    others = [p for p in files if p != solve]
    # the solver's entry replaced by another program's valid entry (foreign), the rest
    # garbled in the middle or truncated
    shutil.copy(others[0], solve)
    for i, p in enumerate(others):
        data = bytearray(p.read_bytes())
        if i % 2:
            p.write_bytes(bytes(data[: len(data) // 2]))
        else:
            data[len(data) // 2] ^= 0xFF
            p.write_bytes(bytes(data))
    p = _run({cc.CACHE_DIR_ENV: str(tmp_path)})
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout == cold.stdout and "Traceback" not in p.stderr
    # every bad entry was treated as a miss and rewritten with a valid one (same keys)
    assert sorted(q for q in work.iterdir() if q.name.endswith(cc.CACHE_SUFFIX)) == files
    good = cc.VerifiedFileCache(str(work))
    for f in files:
        assert good.get(f.name[: -len(cc.CACHE_SUFFIX)]) is not None, f.name


@pytest.mark.slow
def test_whole_program_rebuilt_beside_jax_entries_runs(cold_and_warm, tmp_path):
    """The solver's whole-program entry lost while JAX's entries stay: the next run compiles it
    afresh (not from JAX's cache, whose executables serialize without their kernels on CPU), and
    the run after that loads the rewritten entry and prints the same."""
    _, folder, cold, _, _ = cold_and_warm
    work = tmp_path / os.path.basename(folder)
    shutil.copytree(folder, work)
    for p in work.iterdir():
        if p.name.startswith(cc.EXECUTABLE_PREFIX):
            p.unlink()
    for _ in range(2):
        p = _run({cc.CACHE_DIR_ENV: str(tmp_path)})
        assert p.returncode == 0 and p.stdout == cold.stdout, p.stderr[-2000:]
        assert [q for q in work.iterdir() if q.name.startswith(cc.EXECUTABLE_PREFIX + "solve-")]


@pytest.mark.slow
def test_two_processes_share_an_empty_folder(tmp_path):
    env = _env({cc.CACHE_DIR_ENV: str(tmp_path)})
    procs = [subprocess.Popen(CMD, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs[0][1][-2000:]
    assert outs[0][0] == outs[1][0]
    again = _run({cc.CACHE_DIR_ENV: str(tmp_path)})
    assert again.returncode == 0 and again.stdout == outs[0][0]
    (folder,) = list(tmp_path.iterdir())
    assert not [p for p in folder.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.slow
def test_switched_off_writes_nothing(tmp_path):
    p = _run({cc.CACHE_DIR_ENV: str(tmp_path), cc.CACHE_ENV: "0"}, cmd=[sys.executable, "-m", "tmdopt"])  # the first main job
    assert p.returncode == 0, p.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []
    bad = _run({cc.CACHE_DIR_ENV: str(tmp_path), cc.CACHE_ENV: "sometimes"})
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "TMDOPT_CACHE" in bad.stderr


def test_a_cache_folder_others_can_write_is_refused_with_a_notice(tmp_path):
    """As ssh treats its keys: a cache folder (or the folder holding it) writable by others is not used, with a
    RuntimeWarning; the same folder made private is used."""
    import stat
    import subprocess
    import sys

    root = tmp_path / "shared"
    root.mkdir()
    root.chmod(0o777)
    code = ("import warnings, tmdopt\nfrom tmdopt.core import compile_cache as cc\n"
            "with warnings.catch_warnings(record=True) as w:\n    warnings.simplefilter('always')\n"
            f"    print(cc.enable_compile_cache({str(root / 'c')!r}))\n"
            "    print([str(x.message) for x in w if issubclass(x.category, RuntimeWarning)])\n")
    env = {k: v for k, v in os.environ.items() if k not in ("TMDOPT_CACHE", "JAX_COMPILATION_CACHE_DIR")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    out = p.stdout.splitlines()
    assert out[0] == "None" and "writable by its group or others" in out[1] and "compile cache off" in out[1], p.stdout
    assert cc.unsafe_folder(str(root / "c")) and "writable by its group or others" in cc.unsafe_folder(str(root / "c"))
    root.chmod(0o700)
    (root / "c").chmod(0o700)
    assert cc.unsafe_folder(str(root / "c")) is None
    (root / "c").chmod(0o770)
    assert "writable by its group or others" in cc.unsafe_folder(str(root / "c"))
    assert stat.S_IMODE((root / "c").stat().st_mode) == 0o770
    # the folders it creates are private at every level, whatever the umask
    old = os.umask(0o002)
    try:
        p = subprocess.run([sys.executable, "-c", "import tmdopt\nfrom tmdopt.core import compile_cache as cc\n"
                            f"print(cc.enable_compile_cache({str(root / 'new' / 'deeper' / 'c')!r}))"],
                           capture_output=True, text=True, env=env, timeout=300)
    finally:
        os.umask(old)
    assert p.stdout.strip() == str(root / "new" / "deeper" / "c"), p.stderr[-2000:]
    for f in (root / "new", root / "new" / "deeper", root / "new" / "deeper" / "c"):
        assert stat.S_IMODE(f.stat().st_mode) == 0o700, f

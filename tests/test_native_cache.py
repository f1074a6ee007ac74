"""The native object cache (gearfmu.fmi.native.compile.compile_in_child): an object is filed
under the key of the sources it was compiled from. Found by tests/test_fmu_train.py: with the
key computed again after the compile, a build during which the package's sources changed filed
the old sources' object under the new sources' key, and a later build of those sources took it
(the FlexibleTrain FMU then started from a state 1e-12 off the pythonfmu FMU's)."""
import subprocess
from pathlib import Path

import pytest

from gearfmu.fmi.native import compile as C


def _fake_child(calls):
    def child(definition, objects, timeout):
        calls.append(dict(objects))
        for path in objects.values():
            Path(path).write_bytes(b"object of the sources at compile start")
        return {"init": "sym"}
    return child


def test_sources_changed_during_the_compile_are_not_cached(tmp_path, monkeypatch):
    keys = iter(["k-before", "k-after"])              # the sources change during the compile
    monkeypatch.setenv("GEARFMU_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(C, "cache_key", lambda definition, plat="linux64": next(keys))
    calls = []
    monkeypatch.setattr(C, "_compile_in_child", _fake_child(calls))
    assert C.compile_in_child(Path("X.py"), {"linux64": tmp_path / "x.o"}) == {"init": "sym"}
    assert len(calls) == 1
    cache = tmp_path / "cache"
    assert not cache.exists() or not any(cache.iterdir())   # neither key holds the object


def test_unchanged_sources_are_cached_and_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("GEARFMU_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(C, "cache_key", lambda definition, plat="linux64": "k-same")
    calls = []
    monkeypatch.setattr(C, "_compile_in_child", _fake_child(calls))
    C.compile_in_child(Path("X.py"), {"linux64": tmp_path / "a.o"})
    assert (tmp_path / "cache" / "k-same.o").read_bytes() == b"object of the sources at compile start"
    C.compile_in_child(Path("X.py"), {"linux64": tmp_path / "b.o"})
    assert len(calls) == 1                            # the second build came from the cache
    assert (tmp_path / "b.o").read_bytes() == (tmp_path / "a.o").read_bytes()


def test_compile_child_gets_the_blas_threading_this_process_started_with(tmp_path, monkeypatch):
    """The FlexibleTrain FMU freezes its CMS reduction and static state at build time (numpy /
    LAPACK in the compile child) where the pythonfmu FMU computes them in the host process: the
    two are bit for bit equal only if both BLAS run with the same threads (measured: the static
    state with OPENBLAS_NUM_THREADS=1 differs by 1.8e-7 in kernel units from the default). A
    dask LocalCluster sets OMP_NUM_THREADS=1 etc. in os.environ of the process that starts it,
    after its BLAS was initialised; the child must not inherit that."""
    import subprocess

    import gearfmu
    seen = {}

    class Done(Exception):
        pass

    def run(cmd, env, **kw):
        seen.update(env)
        raise Done

    monkeypatch.setattr(gearfmu, "BLAS_ENV_AT_IMPORT", {"OMP_NUM_THREADS": None,
                                                        "OPENBLAS_NUM_THREADS": "2"})
    monkeypatch.setenv("OMP_NUM_THREADS", "1")              # set after start-up, as dask does
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    monkeypatch.setattr(subprocess, "run", run)
    try:
        C._compile_in_child(Path("X.py"), {"linux64": tmp_path / "x.o"}, 10.0)
    except Done:
        pass
    assert "OMP_NUM_THREADS" not in seen and seen["OPENBLAS_NUM_THREADS"] == "2"


_HOLDER = """
import json, sys, time
from pathlib import Path
from gearfmu.fmi.native import compile as C
cache, signal = Path(sys.argv[1]), Path(sys.argv[2])
with C._compile_locks(cache, ["k-shared"], 60.0):
    print("locked", flush=True)
    deadline = time.monotonic() + 60
    while not signal.exists() and time.monotonic() < deadline:   # the other one waits now
        time.sleep(0.05)
    cache.mkdir(parents=True, exist_ok=True)
    (cache / "k-shared.o").write_bytes(b"the first process's object")
    (cache / "k-shared.json").write_text(json.dumps({"init": "sym-first"}))
print("released", flush=True)
"""


def test_a_second_process_waits_for_the_compile_and_takes_the_object_the_first_filed(
        tmp_path, monkeypatch):
    """Two processes (two test workers, two builds) missing the same object on a cold cache:
    the first holds the compile lock of its key (a real process, flock), the second finds no
    object, waits for the lock, and then takes the object the first filed: compiled once.
    The first files its object only once the second is waiting (the second's poll signals
    it), so the second's first look into the cache found nothing."""
    import subprocess
    import sys
    import time

    cache, signal = tmp_path / "cache", tmp_path / "waiting"
    monkeypatch.setenv("GEARFMU_CACHE_DIR", str(cache))
    monkeypatch.setattr(C, "cache_key", lambda definition, plat="linux64": "k-shared")
    calls = []
    monkeypatch.setattr(C, "_compile_in_child", _fake_child(calls))
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(cache), str(signal)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        waits = []
        real_sleep = time.sleep

        def sleep(s):                                  # the second process's poll
            waits.append(s)
            signal.touch()
            real_sleep(s)

        monkeypatch.setattr(time, "sleep", sleep)
        symbols = C.compile_in_child(Path("X.py"), {"linux64": tmp_path / "b.o"})
        monkeypatch.setattr(time, "sleep", real_sleep)
        assert holder.stdout.readline().strip() == "released"
    finally:
        holder.kill()
        holder.wait(60)
    assert waits, "the second process did not wait for the lock"
    assert calls == [] and symbols == {"init": "sym-first"}
    assert (tmp_path / "b.o").read_bytes() == b"the first process's object"
    # the lock files are next to the cache folder, not in it
    assert sorted(p.name for p in cache.iterdir()) == ["k-shared.json", "k-shared.o"]
    assert [p.name for p in C.lock_dir(cache).iterdir()] == ["k-shared.lock"]


def test_the_compile_lock_excludes_other_processes(tmp_path):
    import subprocess
    import sys

    probe = ("import fcntl, sys\n"
             "f = open(sys.argv[1], 'a')\n"
             "try:\n    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)\n"
             "except BlockingIOError:\n    print('held')\nelse:\n    print('free')\n")
    cache = tmp_path / "cache"
    lock = C.lock_dir(cache) / "k.lock"

    def other():
        return subprocess.run([sys.executable, "-c", probe, str(lock)], capture_output=True,
                              text=True, check=True, timeout=60).stdout.strip()

    with C._compile_locks(cache, ["k"], 60.0):
        assert other() == "held"
    assert other() == "free"
    assert not cache.exists()                   # the lock made no file in the cache folder


def test_a_compile_child_over_its_cpu_limit_is_a_build_error(tmp_path, monkeypatch):
    """The compile child runs under RLIMIT_CPU = ``timeout`` CPU seconds (a loaded machine
    stretches its wall time, not its CPU time): a 1 s limit stops a real compile (importing
    numba and the kernels alone takes more) with a BuildError naming the limit. The wall
    limit is lifted to 600 s here: at WALL_FACTOR x 1 s = 4 s, a loaded machine reached the
    wall limit before the child had used its CPU second (a full suite at load ~10)."""
    import sys

    from gearfmu.errors import BuildError
    if sys.platform == "win32":
        pytest.skip("no RLIMIT_CPU on Windows: only the wall-time limit applies there")
    monkeypatch.setattr(C, "WALL_FACTOR", 600.0)
    definition = Path(__file__).resolve().parent.parent / "fmus" / "GearPair6.py"
    with pytest.raises(BuildError, match=r"CPU-time limit of 1 s"):
        C._compile_in_child(definition, {"linux64": tmp_path / "x.o"}, 1.0)


def test_a_compile_child_over_its_wall_limit_is_a_build_error(tmp_path, monkeypatch):
    """The wall clock bounds the child at WALL_FACTOR x its CPU limit (a child blocked, not
    computing): subprocess's TimeoutExpired becomes a BuildError naming that limit."""
    from gearfmu.errors import BuildError

    def run(cmd, **kw):
        assert kw["timeout"] == C.WALL_FACTOR * 2.0 and "--cpu=2" in cmd
        raise subprocess.TimeoutExpired(cmd, kw["timeout"])

    monkeypatch.setattr(subprocess, "run", run)
    with pytest.raises(BuildError, match=rf"wall-time limit of {C.WALL_FACTOR * 2:g} s"):
        C._compile_in_child(Path("X.py"), {"linux64": tmp_path / "x.o"}, 2.0)

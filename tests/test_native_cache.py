"""The native object cache (gearfmu.fmi.native.compile.compile_in_child): an object is filed
under the key of the sources it was compiled from. Found by tests/test_fmu_train.py: with the
key computed again after the compile, a build during which the package's sources changed filed
the old sources' object under the new sources' key, and a later build of those sources took it
(the FlexibleTrain FMU then started from a state 1e-12 off the pythonfmu FMU's)."""
from pathlib import Path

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

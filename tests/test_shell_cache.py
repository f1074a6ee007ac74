"""The kernel shell's compiled kernel library (gearfmu.fmi.native.kernel_library): the first
load compiles and links it into the cache, a later load takes it from there (counted by
``kernel_library.stats``, not timed); a partial or corrupted library, a corrupted index and a
cached object the linker refuses are built again; frozen parameters at other values get a
library of their own; without a C compiler the shell compiles in process and says so once.

The FMU here is written for the test (one frozen parameter baked into its kernel, so that
the library for another value computes something else); tests/test_fmu_state_cross.py and
the FMU test modules check the shipped FMUs bit for bit on both backends."""
import importlib
import sys
import textwrap

import pytest

from gearfmu.fmi import shell
from gearfmu.fmi.native import kernel_library as KL
from gearfmu.fmi.native.compile import cache_key

DEFINITION = '''
"""q = x + 7 // n, n frozen (baked into the kernel)."""
from gearfmu.fmi import input_, output, parameter
from gearfmu.fmi.native.spec import OK, Layout, NativeSpec
from gearfmu.fmi.shell import KernelSlave


def adapter(cls):
    L = Layout(cls)
    NV, X, Q = L.nv, L["x"], L["q"]
    D = int(cls.table[L["n"]].start)

    def kernels():
        from numba import carray

        def calc(rp, ip, wp, info):
            r = carray(rp, (NV,))
            r[Q] = r[X] + 7 // D
            return OK

        return {"calc": calc}

    return NativeSpec(n_work=1, kernels=kernels, frozen=("n",), frozen_reason="in the kernel")


class ShellCacheDivider(KernelSlave):
    native_adapter = "shellcache_divider:adapter"
    variables = (
        input_("x", "Torque", start=1.0, description="x"),
        output("q", "Torque", depends_on=("x",), description="x + 7 // n"),
        parameter("n", "Integer", start=2, min=1, max=9, description="divisor"),
    )
'''


@pytest.fixture(scope="module")
def divider(tmp_path_factory):
    """The test FMU's class, defined in a file of its own; the kernel cache of this module."""
    src = tmp_path_factory.mktemp("definition")
    (src / "shellcache_divider.py").write_text(textwrap.dedent(DEFINITION))
    sys.path.insert(0, str(src))
    try:
        yield importlib.import_module("shellcache_divider").ShellCacheDivider, \
            tmp_path_factory.mktemp("kernel_cache")
    finally:
        sys.path.remove(str(src))
        sys.modules.pop("shellcache_divider", None)


@pytest.fixture
def cache(divider, monkeypatch):
    cls, cache_dir = divider
    monkeypatch.setenv("GEARFMU_CACHE_DIR", str(cache_dir))
    monkeypatch.setattr(shell, "_COMPILED", {})          # this process loads them again
    return cls, cache_dir


def _q(cls, n=None, x=1.0):
    s = cls(instance_name="d")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    if n is not None:
        s.set_integer([2], [n])
    s.set_real([0], [x])
    s.exit_initialization_mode()
    return s.get_real([1])[0], s


def _library(cls, cache_dir, frozen=()):
    """(library, index) paths of `cls` in `cache_dir` (the key of kernel_library.load)."""
    import hashlib

    key = cache_key(KL.definition_file(cls), "linux64", frozen)
    lib_key = hashlib.sha256(f"{key}\0".encode() + KL.RUNTIME_SOURCE.read_bytes()).hexdigest()[:32]
    return cache_dir / f"{lib_key}.so", cache_dir / f"{lib_key}.so.json"


def _replace(path, data: bytes):
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    tmp.replace(path)


def _counts():
    return dict(KL.stats)


def _diff(before):
    return {k: v - before.get(k, 0) for k, v in KL.stats.items() if v != before.get(k, 0)}


def test_the_second_load_takes_the_library_from_the_cache(cache):
    cls, cache_dir = cache
    KL.load(cls)                                   # compiled and linked here if not yet
    before = _counts()
    fns = KL.load(cls)                             # what a second process does
    assert _diff(before) == {"cached": 1}          # no compile, no link
    assert set(fns) == {"calc"}
    q, s = _q(cls)
    assert q == 1.0 + 7 // 2 and s._k.in_process == ""   # run from the library


@pytest.mark.parametrize("damage", ["partial library", "corrupted library", "corrupted index"])
def test_a_damaged_cache_file_is_built_again(cache, damage):
    cls, cache_dir = cache
    KL.load(cls)
    so, index = _library(cls, cache_dir)
    good = so.read_bytes()
    # damaged files are new files (this process has the library mapped: changing that
    # file in place would change the code it runs)
    if damage == "partial library":
        _replace(so, good[:len(good) // 2])
    elif damage == "corrupted library":
        _replace(so, good[:100] + bytes(256) + good[356:])       # same size, other bytes
    else:
        _replace(index, b'{"kernels": ["calc"], "sha2')
    before = _counts()
    KL.load(cls)
    assert _diff(before) == {"linked": 1}          # linked again from the cached object
    assert so.read_bytes() == good                 # the same link of the same object
    assert KL.load(cls) and _diff(before) == {"linked": 1, "cached": 1}
    assert sorted(p.name for p in cache_dir.iterdir() if p.name.startswith(".")) == []


def test_frozen_values_get_a_library_of_their_own(cache):
    """n = 3 at fmi2ExitInitializationMode: the kernels compiled for n = 3 (7 // 3 = 2), in
    a library filed under the key with that value; the start value's library unchanged."""
    cls, cache_dir = cache
    q, s = _q(cls, n=3, x=0.5)
    assert q == 0.5 + 7 // 3 and s._k.in_process == ""
    assert _library(cls, cache_dir, (("n", 3),))[0].is_file()
    assert _q(cls)[0] == 1.0 + 7 // 2


def test_a_cached_object_that_does_not_link_is_compiled_again(cache):
    cls, cache_dir = cache
    frozen = (("n", 3),)
    KL.load(cls, frozen)
    so, _ = _library(cls, cache_dir, frozen)
    obj = cache_dir / f"{cache_key(KL.definition_file(cls), 'linux64', frozen)}.o"
    _replace(obj, b"not an object")
    so.unlink()
    before = _counts()
    fns = KL.load(cls, frozen)
    assert _diff(before) == {"compiled": 1, "linked": 1}
    assert obj.read_bytes()[:4] == b"\x7fELF" and "calc" in fns


def test_without_a_c_compiler_the_kernels_are_compiled_in_process_said_once(cache, monkeypatch,
                                                                           tmp_path):
    from gearfmu.errors import BuildError

    cls, _ = cache
    monkeypatch.setenv("GEARFMU_CACHE_DIR", str(tmp_path))     # no library to load

    def no_compiler():
        raise BuildError("no compiler")

    monkeypatch.setattr(KL, "find_compiler", no_compiler)
    monkeypatch.setattr(shell, "_SAID", set())
    before = _counts()
    q, s = _q(cls)
    assert q == 1.0 + 7 // 2 and _diff(before) == {}
    said = [m.msg for m in s.log_queue if "compiled in this process" in m.msg]
    assert said == ["ShellCacheDivider: the kernels are compiled in this process (numba, each "
                    "process again), not loaded from a compiled library: no C compiler to "
                    "link the kernel library with (none of $CC, cc, gcc, clang is on PATH)"]
    _, s2 = _q(cls)                                 # a second instance: not said again
    assert not [m for m in s2.log_queue if "compiled in this process" in m.msg]

"""The compiled co-simulation loop: runs of macro steps of a :class:`~gearfmu.cosim.System`
in C when every FMU's fmi2 functions are plain C functions.

The Python master spends about 40 us per macro step in ctypes calls and bookkeeping
(README "Performance"). Here the master hands a run of grid steps to a small C loop
(``fastloop.c`` beside this module) that makes the same FMI calls in the same order with
the same values as :meth:`System._exchange_step <gearfmu.cosim.master.System>`: per macro
step, in the Gauss-Seidel order (or Jacobi: all sets, all steps, all gets),
``fmi2Set<T>`` of the inputs whose values changed (the value-reference plan of
:meth:`Component.plan <gearfmu.cosim.component.Component.plan>`, with the same "values sent
last" buffers), ``fmi2DoStep``, ``fmi2Get<T>`` of the coupling outputs (of every recorded
variable at a step a recorder samples), the signal vectors copied into a row of a
preallocated buffer at the recorders' cadence. It stops at the first status worse than
fmi2Warning (the Python master's rule) and returns which step, FMU and call; the Python
master then takes over from exactly that state (rollback from the checkpoint and retry
with shorter steps on fmi2Discard, :class:`~gearfmu.cosim.errors.FMUError` naming the FMU
and its messages otherwise). A run never passes the next rollback checkpoint
(:attr:`MasterOptions.checkpoint_interval`): the master saves the states there as before.
The results equal the Python loop's bit for bit (``tests/test_cosim_compiled.py``).

The loop is compiled once with the system's C compiler (``$CC``, ``cc``, ``gcc``,
``clang``) into a shared library cached by content next to the native FMU objects
(``~/.cache/gearfmu/native``, ``$GEARFMU_CACHE_DIR``; ``""``: a temporary folder per
process) and loaded with ctypes. :attr:`MasterOptions.compiled_loop`: ``"auto"`` (the
default) uses it when every FMU qualifies and the library can be built, else logs one line
saying why and runs the Python loop; ``"on"`` raises :class:`ConfigurationError` instead;
``"off"`` never uses it. pythonfmu FMUs stay on the Python loop under ``"auto"`` (their
doStep calls into Python: nothing to gain).
"""
from __future__ import annotations

import ctypes
import hashlib
import itertools
import logging
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from ctypes import c_double, c_int64, c_size_t, c_void_p
from pathlib import Path

import numpy as np
from gearfmu.cosim.config import COMPILED_LOOP as MODES

__all__ = ["MODES", "FastLoop", "library", "run_grid"]

_log = logging.getLogger("gearfmu.cosim.fastloop")

#: most macro steps per C run (bounds the record buffers: rows of the signal vectors)
MAX_RUN = 4096
_SOURCE = Path(__file__).with_name("fastloop.c")
_FLAGS = ("-O2", "-shared", "-fPIC", "-ffp-contract=off", "-fno-fast-math")
SET, DOSTEP, GET = 1, 2, 3


class _Read(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("vr", c_void_p), ("n", c_size_t), ("values", c_void_p)]


class _Write(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("vr", c_void_p), ("n", c_size_t), ("values", c_void_p),
                ("src", c_void_p), ("vec", c_void_p), ("is_real", c_int64)]


class _Comp(ctypes.Structure):
    _fields_ = [("instance", c_void_p), ("do_step", c_void_p),
                ("reads_full", c_void_p), ("n_reads_full", c_int64),
                ("reads_min", c_void_p), ("n_reads_min", c_int64),
                ("writes", c_void_p), ("n_writes", c_int64), ("sent", c_int64),
                ("n_log", c_void_p), ("mark", c_int64), ("do_step_calls", c_int64),
                ("do_step_s", c_double), ("exchange_s", c_double)]


class _Snap(ctypes.Structure):
    _fields_ = [("vec", c_void_p), ("rows", c_void_p), ("bytes", c_int64)]


class _Result(ctypes.Structure):
    _fields_ = [("steps", c_int64), ("comp", c_int64), ("call", c_int64), ("status", c_int64),
                ("batch", c_int64)]


class _Args(ctypes.Structure):
    _fields_ = [("comps", c_void_p), ("n_comps", c_int64), ("order", c_void_p),
                ("jacobi", c_int64), ("nsp", c_int64), ("t", c_void_p), ("m", c_int64),
                ("due", c_void_p), ("snaps", c_void_p), ("n_snaps", c_int64),
                ("res", c_void_p)]


# ---------------------------------------------------------------------- the library
def _cache_dir() -> Path | None:
    """The native backend's object cache (gearfmu.fmi.native.compile.cache_dir: the same
    rule, not imported: the master depends on fmpy only)."""
    env = os.environ.get("GEARFMU_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gearfmu" / "native"


def _compiler() -> str | None:
    for name in [os.environ.get("CC")] + ["cc", "gcc", "clang"]:
        if name and shutil.which(name.split()[0]):
            return name
    return None


_LIB: tuple | None = None   # (ctypes library or None, reason it is None)


def library():
    """``(lib, None)``, or ``(None, why not)``: the compiled loop, built on first use."""
    global _LIB
    if _LIB is None:
        _LIB = _load()
    return _LIB


def _load():
    if sys.platform not in ("linux", "darwin"):
        return None, f"the compiled loop is built on Linux and macOS only (here: {sys.platform})"
    cc = _compiler()
    if cc is None:
        return None, "no C compiler ($CC, cc, gcc, clang) to build the compiled loop"
    src = _SOURCE.read_bytes()
    key = hashlib.sha256(b"\0".join([src, cc.encode(), " ".join(_FLAGS).encode(),
                                     platform.machine().encode(), sys.platform.encode()])
                         ).hexdigest()[:20]
    name = f"fastloop-{key}.so"
    cache = _cache_dir()
    tmpdir = None
    try:
        if cache is not None:
            try:
                cache.mkdir(parents=True, exist_ok=True)
            except OSError:
                cache = None
        if cache is None:
            tmpdir = tempfile.mkdtemp(prefix="gearfmu-fastloop-")
        where = Path(tmpdir) if tmpdir else cache
        lib_path = where / name
        if not lib_path.is_file():
            tmp = where / f".{name}.{os.getpid()}"
            r = subprocess.run(cc.split() + list(_FLAGS) + ["-o", str(tmp), str(_SOURCE)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                tmp.unlink(missing_ok=True)
                return None, (f"{cc} failed to build the compiled loop (status "
                              f"{r.returncode}): {r.stderr.strip()[-300:]}")
            os.replace(tmp, lib_path)
        lib = ctypes.CDLL(str(lib_path))
    except OSError as e:
        return None, f"the compiled loop could not be built or loaded: {e}"
    finally:
        if tmpdir is not None:      # loaded (or failed): the file is not needed any more
            shutil.rmtree(tmpdir, ignore_errors=True)
    fn = lib.gf_run
    fn.restype = None
    fn.argtypes = [c_void_p]
    return lib, None


# ---------------------------------------------------------------------- one system's plan
def _address(fn) -> int | None:
    """The C address of a ctypes foreign function, None for anything else (e.g. a Python
    method fmpy keeps instead)."""
    if isinstance(fn, ctypes._CFuncPtr):
        return ctypes.cast(fn, c_void_p).value
    return None


def _ineligible(comp, mode: str) -> str | None:
    if getattr(comp.info, "fmi_version", 2) != 2:
        return (f"FMU {comp.name!r} is an FMI {comp.info.fmi_version}.0 FMU (the compiled loop "
                "calls fmi2 functions; the Python loop runs FMI 3.0 FMUs)")
    tool = (getattr(comp.info.model_description, "generationTool", None) or "")
    if mode == "auto" and "pythonfmu" in tool.lower():
        return (f"FMU {comp.name!r} is a pythonfmu FMU (its doStep calls into Python: "
                "nothing to gain)")
    fns = [comp._do_step_fn] + [r[0] for r in comp._reads_full + comp._reads_min] \
        + [w[0] for w in comp._writes]
    if any(_address(f) is None for f in fns):
        return f"FMU {comp.name!r}: fmpy does not expose its fmi2 functions as C functions"
    return None


class FastLoop:
    """The C structures of one signal layout of a system (rebuilt when it changes).

    Attributes
    ----------
    layout : object
        The system's layout token this plan is for.
    ok : bool
    reason : str or None
        Why the compiled loop is not used (when not ``ok``).
    """

    def __init__(self, system):
        self.layout = system._layout
        self.ok = False
        self.reason = None
        mode = system.options.compiled_loop
        comps = list(system.components.values())
        for c in comps:
            why = _ineligible(c, mode)
            if why:
                self.reason = why
                return
        lib, why = library()
        if lib is None:
            self.reason = why
            return
        self._run = lib.gf_run
        self._comps = comps
        self._keep = []
        self._structs = (_Comp * len(comps))()
        for s, c in zip(self._structs, comps):
            self._fill(s, c)
        index = {c.name: i for i, c in enumerate(comps)}
        jacobi = system.options.algorithm == "jacobi"
        order = range(len(comps)) if jacobi else [index[n] for n in system.order]
        self._order = np.array(list(order), dtype=np.int64)
        self._jacobi = int(jacobi)
        self._vectors = [v for v in system._vectors.values()]
        self._rows = {}       # id(vector) -> (MAX_RUN, len) record buffer
        self._snaps = (_Snap * len(self._vectors))()
        for s, v in zip(self._snaps, self._vectors):
            rows = np.empty((MAX_RUN, v.shape[0]), dtype=v.dtype)
            self._rows[id(v)] = rows
            s.vec, s.rows, s.bytes = v.ctypes.data, rows.ctypes.data, v.nbytes
        self._result = _Result()
        #: the times t[0..m] and the flags due[0..m-1] of a run, filled by the caller
        self.t = np.empty(MAX_RUN + 1)
        self.due = np.zeros(MAX_RUN, dtype=np.uint8)
        self._args = _Args(ctypes.addressof(self._structs), len(comps),
                           self._order.ctypes.data, self._jacobi, 0, self.t.ctypes.data, 0,
                           self.due.ctypes.data, ctypes.addressof(self._snaps),
                           len(self._vectors), ctypes.addressof(self._result))
        self._args_at = ctypes.addressof(self._args)
        self.ok = True

    def _fill(self, s: _Comp, c) -> None:
        def reads(lst):
            arr = (_Read * max(len(lst), 1))()
            for r, (fn, _, vr, n, buf) in zip(arr, lst):
                r.fn, r.vr, r.n, r.values = _address(fn), ctypes.addressof(vr), n, \
                    ctypes.addressof(buf)
            self._keep.append(arr)
            return ctypes.addressof(arr), len(lst)

        s.instance = c.fmu.component
        s.do_step = _address(c._do_step_fn)
        s.reads_full, s.n_reads_full = reads(c._reads_full)
        s.reads_min, s.n_reads_min = reads(c._reads_min)
        ws = (_Write * max(len(c._writes), 1))()
        for w, (fn, _, vr, n, buf, _, vec, _, src) in zip(ws, c._writes):
            w.fn, w.vr, w.n, w.values = _address(fn), ctypes.addressof(vr), n, \
                ctypes.addressof(buf)
            w.src, w.vec = src.ctypes.data, vec.ctypes.data
            w.is_real = 1 if buf._type_ is ctypes.c_double else 0
        self._keep.append(ws)
        s.writes, s.n_writes = ctypes.addressof(ws), len(c._writes)
        s.n_log = ctypes.addressof(c._n_log)

    def run(self, m: int, nsp: bool) -> _Result:
        """Macro steps ``[t[j], t[j+1]]``, ``j < m <= MAX_RUN``, of the buffers :attr:`t`
        and :attr:`due` (``due[j]``: a recorder samples ``t[j+1]``). The components' Python
        state (values sent last, log mark, call counts and times) is carried into and out
        of the C loop."""
        for s, c in zip(self._structs, self._comps):
            s.sent = 1 if c._sent else 0
            s.do_step_calls = 0
            s.do_step_s = s.exchange_s = 0.0
        args = self._args
        args.m = m
        args.nsp = 1 if nsp else 0
        self._run(self._args_at)
        res = self._result
        for s, c in zip(self._structs, self._comps):
            c._sent = bool(s.sent)
            if c._sent:
                for w in c._writes:
                    w[7] = tuple(w[4])
            if s.do_step_calls:
                c._mark = s.mark
                c.do_step_calls += s.do_step_calls
                c.do_step_time += s.do_step_s
            c.exchange_time += s.exchange_s
        return res

    def rows(self, vec) -> np.ndarray:
        """The record buffer of signal vector `vec` (row j: the vector after step j)."""
        return self._rows[id(vec)]


# ---------------------------------------------------------------------- the master's side
def run_grid(system, fast: FastLoop, k_end: int) -> None:
    """Advance `system` along its grid to index `k_end` with the compiled loop, as
    :meth:`System._run_until <gearfmu.cosim.master.System>` does step by step: the same
    checkpoints, rollback log, statistics and samples; a failing step goes to the Python
    master's handling from the state the C loop stopped in."""
    g = system.grid
    o = system.options
    snap = g.snap
    rollback = system.can_rollback and o.max_rejections > 0
    nsp = not system.can_rollback
    recs = system._recorders
    t_buf, due = fast.t, fast.due
    while system._k < k_end:
        k0 = system._k
        if rollback and (system._ckpt is None
                         or len(system._ckpt[2]) >= o.checkpoint_interval):
            system._checkpoint(system.time)
        m = min(k_end - k0, MAX_RUN)
        if rollback:
            m = min(m, o.checkpoint_interval - len(system._ckpt[2]))
        # the times and the recorders' choices exactly as the Python loop makes them (a
        # few hundred ns a step: cheaper than numpy for the short runs between checkpoints)
        times = [system.time]
        wants = [[] for _ in recs]
        for j in range(m):
            k = k0 + j + 1
            tk = g.time(k)
            times.append(tk)
            d = 0
            for w, r in zip(wants, recs):
                if r._wants(tk, k, True, snap):
                    w.append(j)
                    d = 1
            due[j] = d
        t_buf[:m + 1] = times
        res = fast.run(m, nsp)
        s = int(res.steps)
        if s:
            if rollback:
                system._ckpt[2].extend(zip(times[:s], times[1:s + 1], itertools.repeat(1)))
            system.stats.steps += s
            system.stats.iterations += s
            system.stats.substeps += s
            for r, w in zip(recs, wants):
                if w and w[0] < s:
                    sel = np.array([j for j in w if j < s], dtype=np.intp)
                    r._append(t_buf[1:][sel], fast.rows, sel)
            system._k = k0 + s
            system.time = times[s]
            system._on_grid = True
        if res.comp < 0:
            continue
        c = fast._comps[res.comp]
        a, b = times[s], times[s + 1]
        call, status = int(res.call), int(res.status)
        if call == DOSTEP and status == 2:   # fmi2Discard: the master's rollback and retry
            system._advance(b, bool(due[s]), first=(c, a, b))
            system._plain_step_done(b - a)
            system._k += 1
            system.time = b
            system._on_grid = True
            system._sample()
            continue
        if call == DOSTEP:
            if status == 4:
                c.fatal = True
            raise c.error("fmi2DoStep", status, a, f"step {b - a:.6g} s")
        if call == SET:
            raise c.error(c._writes[int(res.batch)][1], status, a)
        reads = c._reads_full if due[s] else c._reads_min
        raise c.error(reads[int(res.batch)][1], status, b)

"""The CLI under faults (issue 22, part 3): an output folder that cannot be created or
written, a file-size limit hit mid-run (``ulimit -f``), SIGTERM during ``gearfmu run`` and
during its sweep. Each ends with one clear line on stderr and a non-zero status, leaves no
temporary file and no file that looks complete (``summary.json``: ``"complete": false``
with the reason), and a sweep resumes after SIGTERM as after Ctrl-C.

Every run is ``python -m gearfmu.cli`` in a subprocess; the direct-mode GearPair5 scenario
needs no FMU build (the fault paths are those of a co-simulation: the same writer, the same
summary). SIGTERM is sent only once the run has demonstrably started (a file it writes at
its start exists), and every wait is bounded.

Root ignores permission bits, so "cannot be created" is a folder under a regular file
(mkdir: ENOTDIR), and "cannot be written" an existing folder made immutable with
``chattr +i`` (EPERM even for root; skipped where the file system or the capabilities do
not allow it).
"""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

GEAR = """\
name = "g5"
mode = "direct"
main = "gear"
[fmus.gear]
model = "GearPair5"
[fmus.gear.parameters]
omega1 = 417.636358875631
[run]
stop = {stop}
step = 2.9384046772468855e-05
{sweep}"""

# one continued branch of 14 values; each point integrates 400 mesh periods (about a
# second): the sweep runs for well over the time a SIGTERM takes to arrive
SWEEP = """\
[sweep]
parameter = "gear.omega1"
start = 300.0
stop = 560.0
num = 14
direction = "up"
continuation = true
transient = 400
points = 8
"""


def _scenario(tmp_path, stop=0.002, sweep=""):
    p = tmp_path / "g5.toml"
    p.write_text(GEAR.format(stop=stop, sweep=sweep))
    return p


def _cmd(*args):
    return [sys.executable, "-m", "gearfmu.cli", *map(str, args)]


def _cli(*args, cwd, timeout=240, **kw):
    return subprocess.run(_cmd(*args), cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, **kw)


def _leftovers(folder):
    """Temporary files of the atomic writer left anywhere under `folder`."""
    return [os.path.join(d, f) for d, _, fs in os.walk(folder) for f in fs
            if f.startswith(".tmp-")]


def _wait_for(cond, proc, timeout):
    """Poll `cond()` until true (bounded); fails if the process ended first."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"process ended ({proc.returncode}) before the condition:\n{err}")
        time.sleep(0.05)
    proc.kill()
    proc.communicate()
    pytest.fail(f"condition not met within {timeout} s")


def _one_line(stderr, start):
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    assert lines and lines[-1].startswith(start), stderr
    return lines[-1]


def test_output_folder_under_a_file_cannot_be_created(tmp_path):
    """--out afile/sub: mkdir fails with ENOTDIR; status 2, one line, nothing written."""
    path = _scenario(tmp_path)
    (tmp_path / "afile").write_text("x")
    r = _cli("run", path, "--out", "afile/sub", "--no-progress", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == ("gearfmu run: output folder afile/sub: cannot be created: "
                                "Not a directory"), r.stderr
    assert (tmp_path / "afile").read_text() == "x"
    assert not (tmp_path / "results").exists()


def test_immutable_output_folder_cannot_be_written(tmp_path):
    """An existing folder with the immutable attribute: the probe write fails (EPERM, also
    for root); status 2, one line, before any work."""
    out = tmp_path / "ro"
    out.mkdir()
    if subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i not available here (file system or capability)")
    try:
        r = _cli("run", _scenario(tmp_path), "--out", out, "--no-progress", cwd=tmp_path)
    finally:
        subprocess.run(["chattr", "-i", str(out)], check=True)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (f"gearfmu run: output folder {out}: is not writable: "
                                "Operation not permitted"), r.stderr
    assert list(out.iterdir()) == []


def test_python_ignores_sigxfsz():
    """What a write over RLIMIT_FSIZE does depends on SIGXFSZ: Python ignores it at start
    (and the CLI sets it so again), so the write fails with EFBIG instead of the kernel
    killing the process. Checked, not assumed."""
    r = subprocess.run([sys.executable, "-c", "import signal; print(int(signal.getsignal("
                        "signal.SIGXFSZ) == signal.SIG_IGN))"], capture_output=True, text=True,
                       timeout=60)
    assert r.stdout.strip() == "1"


def test_file_size_limit_mid_run(tmp_path):
    """RLIMIT_FSIZE of 64 KiB in the child: summary.json (a few KiB) is written at the start,
    timeseries.csv (341 rows of 24 columns at 17 digits, about 190 KiB) hits the limit. One
    line naming the file and EFBIG's message, status 1, no timeseries.csv and no temporary
    file, summary.json says complete false with the reason."""
    limit = 64 * 1024

    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    # the same run once without the limit: with numba's disk cache still empty (a fresh
    # checkout), the limited run would also hit the limit writing the compiled kernels
    # there (files over 64 KiB), which prints a CacheWarning (gearfmu._jit) before the line
    warm = _cli("run", _scenario(tmp_path, stop=0.01), "--out", tmp_path / "warm",
                "--no-progress", cwd=tmp_path)
    assert warm.returncode == 0, warm.stderr
    out = tmp_path / "o"
    r = _cli("run", _scenario(tmp_path, stop=0.01), "--out", out, "--no-progress",
             cwd=tmp_path, preexec_fn=preexec)
    assert r.returncode == 1, (r.returncode, r.stderr)
    assert r.stderr.strip() == f"gearfmu run: {out / 'timeseries.csv'}: File too large", r.stderr
    assert not (out / "timeseries.csv").exists()
    assert _leftovers(tmp_path) == []
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False
    assert s["reason"].startswith("failed writing results: OSError: [Errno 27] File too large")


LOST_IN_CALLBACK = """\
import ctypes, ctypes.util, signal, sys
from gearfmu import signals
signals.install()
libc = ctypes.CDLL(ctypes.util.find_library("c"))
CMP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
def cmp(a, b):          # the handler runs here, inside a ctypes callback
    signal.raise_signal(signal.SIG{name})
    return 0
arr = (ctypes.c_int * 2)(2, 1)
libc.qsort(arr, 2, ctypes.sizeof(ctypes.c_int), CMP(cmp))
print("went on")        # the handler's exception was lost ...
try:
    signals.check()     # ... and the record raises it again
except KeyboardInterrupt as e:
    print(" ".join([type(e).__name__, getattr(e, "signal_name", "")]).strip())
    sys.exit(0)
print("lost")
"""


@pytest.mark.parametrize("name, raised", [("TERM", "Terminated SIGTERM"),
                                          ("INT", "KeyboardInterrupt")])
def test_signal_lost_in_a_ctypes_callback_is_raised_again(name, raised):
    """The CI failure of session 6: SIGTERM arrived while llvmlite's object-cache callback
    ran (numba compiling), the handler's exception was printed as "Exception ignored" and
    the run ended with status 0. A signal raised inside a ctypes callback (libc qsort's
    comparison) shows the loss; gearfmu.signals.check() raises the recorded signal after it."""
    r = subprocess.run([sys.executable, "-c", LOST_IN_CALLBACK.format(name=name)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["went on", raised], (r.stdout, r.stderr)
    assert "Exception ignored" in r.stderr       # the loss is Python's, not ours


@pytest.mark.parametrize("sig, line, reason", [
    (signal.SIGTERM, "gearfmu run: terminated by SIGTERM", "interrupted by SIGTERM"),
    (signal.SIGINT, "gearfmu run: interrupted;", "interrupted"),
])
def test_signal_during_run(tmp_path, sig, line, reason):
    """SIGTERM (or SIGINT, the path it shares) once summary.json says the run is running:
    status 128 + the signal number, a last line saying so, summary.json complete false with
    the reason, no temporary file; what timeseries.csv there is holds as many samples as
    the summary says."""
    # a co-simulation steps in Python and is interrupted at once; a direct run is one
    # kernel call, interrupted when it returns: a run of a few seconds either way
    out = tmp_path / "o"
    p = subprocess.Popen(_cmd("run", _scenario(tmp_path, stop=3.0), "--out", out,
                              "--no-progress"), cwd=tmp_path, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: (out / "summary.json").exists(), p, 120)
        p.send_signal(sig)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 128 + sig, err
    _one_line(err, line)
    s = json.loads((out / "summary.json").read_text())
    # "interrupted" alone or "interrupted at t = ..." (by SIGINT), never "... by SIGTERM"
    assert s["complete"] is False and s["reason"].split(" at t")[0] == reason, s
    assert _leftovers(tmp_path) == []
    if (out / "timeseries.csv").exists():
        rows = (out / "timeseries.csv").read_text().strip().splitlines()
        assert len(rows) - 1 == s["samples"]


_HALF_BUILT = r"""
import sys
import gearfmu.commands
from gearfmu import cli

class HalfBuilt:                      # as llvmlite's ObjectRef when a signal lands in __init__
    def __del__(self):
        raise AttributeError("'ValueRef' object has no attribute '_as_parameter_'")

def interrupted(*a, **k):
    gearfmu.commands.left = HalfBuilt()        # collected at exit, after main returned
    raise KeyboardInterrupt

gearfmu.commands.train_modes_command = interrupted
sys.exit(cli.main(["train-modes", "x.toml"]))
"""


def test_interrupt_line_stays_last_when_a_destructor_fails_at_exit(tmp_path):
    """An interrupt that lands inside a library's constructor (numba compiling its kernels
    when a run starts with an empty cache: llvmlite's ObjectRef) leaves an object whose
    destructor fails when it is collected at exit: "Exception ignored in ..." came after the
    CLI's interrupt line (test_signal_during_run failed so in a full suite). Status 130, and
    the interrupt line is the last one of stderr."""
    r = subprocess.run([sys.executable, "-c", _HALF_BUILT], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 130, r.stderr
    _one_line(r.stderr, "gearfmu train-modes: interrupted;")


def test_sigterm_during_sweep_then_resume(tmp_path):
    """SIGTERM once the first point of the sweep is stored: status 143, one line that says
    rerun to resume, sweep.json and summary.json complete false with the reason; the rerun
    reuses every stored point, computes only the others and ends complete (status 0)."""
    path = _scenario(tmp_path, sweep=SWEEP)
    out = tmp_path / "o"
    points = out / "sweep" / "points"
    p = subprocess.Popen(_cmd("run", path, "--out", out, "--no-progress"), cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: points.is_dir() and any(points.glob("*.npz")), p, 180)
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 128 + signal.SIGTERM, err
    _one_line(err, "gearfmu run: sweep interrupted by SIGTERM: rerun to resume")
    man = json.loads((out / "sweep" / "sweep.json").read_text())
    assert man["complete"] is False and man["reason"] == "interrupted by SIGTERM: rerun to resume"
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False
    assert s["reason"] == "sweep interrupted by SIGTERM: rerun to resume"
    assert _leftovers(tmp_path) == []
    stored = len(list(points.glob("*.npz")))
    assert 1 <= stored < 14, stored    # the SIGTERM came mid-sweep
    r = _cli("run", path, "--out", out, "--no-progress", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (f"14 points ({14 - stored} computed, {stored} reused, 0 failed)"
            in r.stdout), r.stdout
    assert json.loads((out / "summary.json").read_text())["complete"] is True
    assert json.loads((out / "sweep" / "sweep.json").read_text())["complete"] is True

"""The signals that end a run, made impossible to lose.

Python runs a signal handler in the main thread at the next bytecode it executes. When that
bytecode is inside a ctypes callback (llvmlite's object-cache hook while numba compiles, an
FMU's logger), the exception the handler raises is printed as "Exception ignored on calling
ctypes callback function" and lost: the run went on and ended with status 0 (seen on CI, a
SIGTERM during the first compile of a kernel). The handlers here record the signal before
they raise; :func:`check`, called at the runner's safe points (between macro steps, after a
kernel returns), raises it again when it was lost. The CLI installs them
(:func:`install`) and clears the record when it has reported the interrupt."""
from __future__ import annotations

import signal
import threading

_pending: list = []


class Terminated(KeyboardInterrupt):
    """Raised in the main thread by SIGTERM (:func:`install`): the path of Ctrl-C (results
    so far written, ``"complete": false``, a sweep resumes on a rerun), exit status 128 +
    the signal number."""

    def __init__(self, signum: int):
        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        super().__init__(self.signal_name)


def _exception(signum: int) -> KeyboardInterrupt:
    return Terminated(signum) if signum == signal.SIGTERM else KeyboardInterrupt()


def _handler(signum, frame):
    _pending.append(signum)
    raise _exception(signum)


def install() -> None:
    """SIGTERM raises :class:`Terminated` and SIGINT ``KeyboardInterrupt`` in the main thread,
    each recorded for :func:`check` (so ``kill PID``, a job scheduler's time limit,
    ``docker stop`` end a run as Ctrl-C does); SIGXFSZ is ignored (Python's default, made
    explicit), so a write over a file-size limit (``ulimit -f``) fails with EFBIG, an
    OSError, instead of killing the process. Does nothing outside the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGTERM, _handler)
    signal.signal(signal.SIGINT, _handler)
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def check() -> None:
    """Raise the interrupt of a signal whose handler's exception was lost (see the module
    docstring); nothing when no signal is recorded."""
    if _pending:
        signum = _pending[0]
        _pending.clear()
        raise _exception(signum)


def clear() -> None:
    """Forget the recorded signals (the interrupt has been reported)."""
    _pending.clear()

"""End a process that has loaded pythonfmu FMUs without going through interpreter shutdown.

Processes that loaded a pythonfmu FMU could abort at exit ("corrupted double-linked list",
exit code 134), and a command-line tool or test run that did its work would then report
failure. Root cause, found with valgrind: pythonfmu 0.7.0's library destructor
(``finalizePythonInterpreter``) assigns to its global ``std::shared_ptr`` after the C++
static destructors have already destroyed it, at exit or whenever the library is unloaded;
the freed block is released again and the heap corrupted, so some later ``free`` aborts
(often in another library's destructor). gearfmu FMUs avoid this in their binary shim
(:mod:`gearfmu.fmi.cbridge`: the library is never unloaded and its state is released at
exit while it is still alive), and valgrind shows no invalid access any more.

Belt and braces, for FMUs of other origins and for whatever else may run during
finalisation: programs that load FMUs end with :func:`os._exit` once their work is done,
after flushing what Python would have flushed (``sys.stdout``, ``sys.stderr``, the
``logging`` handlers). That skips interpreter finalisation, ``atexit`` handlers registered
earlier and the shared libraries' destructors; files are closed by the kernel.

* :func:`exit_now` - flush and ``os._exit(status)``.
* :func:`run_and_exit` - run a ``main()`` and exit with its status this way (for the CLI).
* :func:`exit_at_shutdown` - register :func:`exit_now` to run first at interpreter shutdown
  (``atexit``), for programs such as pytest that know their status late. Tools that
  save data in their own ``atexit`` handlers registered earlier (``coverage run``) lose it;
  ``tests/conftest.py`` therefore honours ``GEARFMU_NORMAL_EXIT=1``.
"""
from __future__ import annotations

import atexit
import logging
import os
import sys
import traceback
from typing import NoReturn
from collections.abc import Callable

__all__ = ["exit_now", "run_and_exit", "exit_at_shutdown", "exit_status"]


def exit_status(code) -> int:
    """The process exit status for a ``SystemExit.code``-like value (None -> 0, str -> 1)."""
    if code is None:
        return 0
    if isinstance(code, bool):
        return int(code)
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


def exit_now(status: int = 0) -> NoReturn:
    """Flush stdout, stderr and logging, then end the process with ``os._exit(status)``."""
    try:
        logging.shutdown()
    except Exception:  # noqa: BLE001 - exiting regardless
        pass
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        try:
            if stream is not None:
                stream.flush()
        except Exception:  # noqa: BLE001
            pass
    os._exit(int(status))


def run_and_exit(main: Callable[[], object]) -> NoReturn:
    """Run `main()` and end the process with its status via :func:`exit_now`.

    Parameters
    ----------
    main : callable
        Returns the status (int or None) or raises ``SystemExit``. Any other exception is
        printed with its traceback and gives status 1; ``KeyboardInterrupt`` gives 130.

    Examples
    --------
    A console script ``gearfmu = gearfmu.cli:entry`` with::

        def entry():
            run_and_exit(main)
    """
    try:
        status = exit_status(main())
    except SystemExit as e:
        status = exit_status(e.code)
    except KeyboardInterrupt:
        status = 130
    except BaseException:  # noqa: BLE001
        traceback.print_exc()
        status = 1
    exit_now(status)


def exit_at_shutdown(get_status: Callable[[], int]) -> None:
    """At interpreter shutdown, before any other exit handler, call ``exit_now(get_status())``.

    ``atexit`` runs handlers last-registered-first, so the handler is registered as late as
    possible by the caller (e.g. in ``pytest_unconfigure``).
    """
    atexit.register(lambda: exit_now(get_status()))

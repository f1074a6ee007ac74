"""Shared test configuration of gearfmu.

Hooks
-----
Process exit
    A process that loaded pythonfmu FMUs could abort at interpreter exit ("corrupted
    double-linked list", exit code 134; see docs in :mod:`gearfmu.fmi.process`), and a test
    run that passed would then report failure. After pytest has finished (summary printed,
    exit status final), the run ends with ``os._exit(status)`` after flushing stdout, stderr
    and logging, skipping interpreter finalisation. Set ``GEARFMU_NORMAL_EXIT=1`` to get
    the normal shutdown (e.g. when calling ``pytest.main()`` from a longer-lived process).

Temporary folder
    The whole run (pytest's own tmp_path folders, fmpy's extractions, the co-simulation
    master's temporary FMU folders, dask workers and child processes, which inherit
    ``TMPDIR``) uses one folder ``gearfmu-tests-*`` in the system's temp folder, removed when
    the run ends: extraction folders of FMUs freed late, of processes killed on purpose (the
    sweep crash tests) or ended with ``os._exit`` are not left behind. Set
    ``GEARFMU_KEEP_TMP=1`` to keep it (its path is printed).

Fixtures
--------
fmu_path (session)
    ``fmu_path("Motor", backend="native") -> Path``: a registered FMU
    (``gearfmu.fmi.build.REGISTERED_FMUS``) built once per session and backend into a
    temporary directory (``backend="pythonfmu"``: the Python-plugin FMU).
backend
    ``"native"`` and ``"pythonfmu"``: for tests that run on both backends
    (``fmu_path(name, backend)``).
open_fmu
    ``open_fmu(path, instance_name="inst") -> (FMU2Slave, log)``: an instantiated fmpy
    slave whose log messages are collected in ``log`` as ``(status, category, message)``
    (except the warning that the imported gearfmu differs from the bundled copy, which
    editing the tree during a run causes); freed at the end of the test. Each FMU file is
    extracted once per session.
"""
from __future__ import annotations

import os

import pytest

from gearfmu.fmi.process import exit_at_shutdown


def pytest_configure(config):
    import tempfile
    root = tempfile.mkdtemp(prefix="gearfmu-tests-")
    config._gearfmu_tmp = (root, os.environ.get("TMPDIR"), tempfile.tempdir)
    os.environ["TMPDIR"] = root
    tempfile.tempdir = root


def _remove_session_tmp(config):
    import shutil
    import tempfile
    saved = getattr(config, "_gearfmu_tmp", None)
    if saved is None:
        return
    root, env, tdir = saved
    config._gearfmu_tmp = None
    if env is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = env
    tempfile.tempdir = tdir
    if os.environ.get("GEARFMU_KEEP_TMP"):
        print(f"\ngearfmu tests: temporary files kept in {root}")
    else:
        shutil.rmtree(root, ignore_errors=True)


def pytest_sessionstart(session):
    session.config._gearfmu_session = session


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    _remove_session_tmp(config)
    session = getattr(config, "_gearfmu_session", None)
    if session is None or os.environ.get("GEARFMU_NORMAL_EXIT"):
        return
    # session.exitstatus is what pytest's main() returns; the atexit handler runs after
    # pytest has returned it, before interpreter finalisation.
    exit_at_shutdown(lambda: int(session.exitstatus))


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    from gearfmu.fmi.build import build_fmu

    outdirs = {}
    built = {}

    def get(name: str, backend: str = "native"):
        if (name, backend) not in built:
            if backend not in outdirs:
                outdirs[backend] = tmp_path_factory.mktemp(f"fmus_{backend}")
            built[name, backend] = build_fmu(name, outdirs[backend], backend=backend)
        return built[name, backend]

    return get


@pytest.fixture(params=["native", "pythonfmu"])
def backend(request):
    return request.param


@pytest.fixture(scope="session")
def _unzipped(tmp_path_factory):
    import fmpy

    dirs = {}

    def get(path):
        key = os.fspath(path)
        if key not in dirs:
            dirs[key] = fmpy.extract(key, unzipdir=str(tmp_path_factory.mktemp("unzipped")))
        return dirs[key]

    return get


@pytest.fixture
def open_fmu(_unzipped):
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    opened = []

    def open_(path, instance_name: str = "inst", logging_on: bool = False):
        md = read_model_description(os.fspath(path))
        log = []

        def logger(env, name, status, category, message):
            message = message.decode()
            # The FMU bundles the source tree as it was at build time; if the tree changed
            # since this process imported gearfmu (someone editing during the run), the
            # slave warns that it runs the imported copy. Tested in test_fmi_infra.py;
            # not a result of the test at hand, so it is not collected here.
            if "differs from the copy bundled in the FMU" not in message:
                log.append((status, (category or b"").decode(), message))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=_unzipped(path),
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=instance_name)
        slave.instantiate(callbacks=callbacks, loggingOn=logging_on)  # keeps callbacks alive
        free = slave.freeInstance

        def free_once():  # a test may free early; freeing twice would touch freed memory
            if slave in opened:
                opened.remove(slave)
                free()

        slave.freeInstance = free_once
        opened.append(slave)
        return slave, log

    yield open_
    for slave in list(opened):
        slave.freeInstance()

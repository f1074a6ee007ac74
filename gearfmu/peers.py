"""Run gearfmu's FMUs and exported SSP archives in two co-simulation engines nobody here
wrote: libcosim (Open Simulation Platform; ``pip install libcosimpy``) and Ecos
(``pip install ecospy tbb``). Install both with ``pip install "gearfmu[peers]"``.

Set-up that the engines need and do not do themselves
------------------------------------------------------
* Ecos's library needs ``libtbb.so.12``. The ``tbb`` package installs it into
  ``<prefix>/lib``, which is not on the loader's path. :func:`setup_ecos` loads it first
  (``RTLD_GLOBAL``, so that ``libecosc.so`` finds it already loaded) and prepends its
  directory to ``LD_LIBRARY_PATH`` for child processes (Ecos's ``proxyfmu``).
* ecospy 0.7.2 installs ``binaries/proxyfmu`` (out-of-process FMUs,
  ``proxyfmu://localhost?file=...``) and ``binaries/ecos`` without their exec bit;
  :func:`setup_ecos` sets it when the file is writable (else the reason is in
  :func:`ecos_proxy_problem`).
* In a shell, the same for the ``ecos`` command line: ``eval "$(python -m gearfmu.peers
  env)"`` prints the ``export LD_LIBRARY_PATH=...`` line.

Running
-------
:func:`run` runs one system in this process and returns the end time and the values read
(``"<component>.<variable>"``). ``spec`` is a dict:

``engine``      ``"libcosim"`` or ``"ecos"``
``route``       ``"api"`` (the engine's own calls: add the FMUs, set the parameters, connect),
                ``"ssp"`` (an SSP archive), ``"osp"`` (libcosim: an ``OspSystemStructure.xml``)
``components``  (api) list of ``{"name", "path", "parameters"}``
``connections`` (api) list of ``"a.x -> b.y"``
``ssp`` / ``osp`` (ssp/osp) the file
``step``        communication step [s]; for the ssp route None means: libcosim takes it from
                the archive's OSP annotation; for Ecos (whose API needs a step) it is read
                from the archive by :func:`read_experiment`
``steps``       number of macro steps (default: (stop - start) / step of the archive)
``read``        variables to read at the end
``parameter_set`` (Ecos, ssp route) name of the set applied at init (default: the SSD's
                name, which is what :func:`gearfmu.cosim.ssp.write_ssp` names every set)
``proxy``       (Ecos) load each FMU out of process through ``proxyfmu`` (it writes
                ``logs/<instance>.txt`` into the working directory)
``log_level``   engine log level (default ``"warning"``)
``observe``     (libcosim) ``"last"``: attach the last-value observer only for the last step
                (it reads every variable of every FMU after each step it observes)

:func:`run_subprocess` runs a spec in a child process (``python -m gearfmu.peers run``):
libcosim aborts the process on some FMU errors (exit 134) and segfaulted on an SSP without a
step, so hosts that must survive such cases (the tests) keep each run in a child.

What the engines do with the step
---------------------------------
libcosim counts time in integer nanoseconds and truncates a step given in seconds (the
SSP's ``baseStepSize``) to whole nanoseconds: T_M = 313429.83 ns runs as 313429 ns, and
600 steps end 499 ns (2.7e-6 relative) before the scenario's stop time. Export with
``gearfmu export-ssp --exact-ns-step`` for a step it represents exactly. Ecos takes the
step as a double and accumulates ``t += h``.

This module imports nothing from gearfmu, so that it runs as a plain file in a child
process (:func:`run_subprocess`) that has not imported the package.
"""
from __future__ import annotations

import ctypes
import json
import os
import stat
import subprocess
import sys
import time as _time
from pathlib import Path

__all__ = ["PeerUnavailable", "setup_ecos", "setup_libcosim", "tbb_library_dir",
           "child_environment", "ecos_proxy_problem", "run", "run_subprocess",
           "read_experiment", "ENGINES",
           "RESULT_MARK"]

ENGINES = ("libcosim", "ecos")
RESULT_MARK = "GEARFMU-PEERS-RESULT "


class PeerUnavailable(RuntimeError):
    """The engine's Python package does not import (the message says why)."""


# ---------------------------------------------------------------------------- set-up
def tbb_library_dir() -> Path | None:
    """The directory holding ``libtbb.so.12`` from the ``tbb`` package, or None."""
    cands = [Path(sys.prefix) / "lib"]
    try:
        from importlib.metadata import PackageNotFoundError, files
        try:
            for f in files("tbb") or ():
                if f.name == "libtbb.so.12":
                    cands.insert(0, Path(f.locate()).parent)
        except PackageNotFoundError:
            pass
    except ImportError:  # pragma: no cover
        pass
    for d in cands:
        if (d / "libtbb.so.12").exists():
            return d.resolve()
    return None


def child_environment(env: dict | None = None) -> dict:
    """A copy of `env` (default ``os.environ``) with the tbb directory first on
    ``LD_LIBRARY_PATH``."""
    env = dict(os.environ if env is None else env)
    d = tbb_library_dir()
    if d is not None:
        parts = [p for p in env.get("LD_LIBRARY_PATH", "").split(os.pathsep) if p]
        if str(d) not in parts:
            env["LD_LIBRARY_PATH"] = os.pathsep.join([str(d)] + parts)
    return env


def _ecos_binaries() -> Path | None:
    import importlib.util
    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(list(spec.submodule_search_locations)[0]) / "binaries"


_PROXY_PROBLEM: str | None = None


def ecos_proxy_problem() -> str | None:
    """Why Ecos's ``proxyfmu`` cannot run (None: it can), after :func:`setup_ecos`."""
    return _PROXY_PROBLEM


def setup_ecos():
    """Make ``ecospy`` importable and its helpers runnable; return the module.

    Loads ``libtbb.so.12`` from the ``tbb`` package, puts its directory on
    ``LD_LIBRARY_PATH`` for child processes and sets the exec bit of ``binaries/proxyfmu``
    and ``binaries/ecos`` where the files are writable.

    Raises
    ------
    PeerUnavailable
        ecospy or tbb is not installed, or the library does not load.
    """
    global _PROXY_PROBLEM
    if "ecospy" in sys.modules:
        return sys.modules["ecospy"]
    bins = _ecos_binaries()
    if bins is None:
        raise PeerUnavailable("ecospy is not installed (pip install ecospy tbb, or "
                              "pip install -e '.[peers]')")
    d = tbb_library_dir()
    if d is None:
        raise PeerUnavailable("ecospy needs libtbb.so.12: pip install tbb")
    try:
        ctypes.CDLL(str(d / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
    except OSError as e:
        raise PeerUnavailable(f"libtbb.so.12 does not load: {e}") from e
    os.environ["LD_LIBRARY_PATH"] = child_environment()["LD_LIBRARY_PATH"]
    _PROXY_PROBLEM = None
    for name in ("proxyfmu", "ecos"):
        f = bins / name
        if not f.exists():
            if name == "proxyfmu":
                _PROXY_PROBLEM = f"{f} is missing"
            continue
        mode = f.stat().st_mode
        if not mode & stat.S_IXUSR:
            try:
                f.chmod(mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            except OSError as e:
                if name == "proxyfmu":
                    _PROXY_PROBLEM = (f"{f} has no exec bit and cannot be changed ({e}); "
                                      f"run: chmod +x {f}")
    try:
        import ecospy
    except (ImportError, OSError) as e:
        raise PeerUnavailable(f"ecospy does not import: {e}") from e
    return ecospy


def setup_libcosim():
    """Import ``libcosimpy``; return the module.

    Raises
    ------
    PeerUnavailable
        libcosimpy is not installed or its library does not load.
    """
    try:
        import libcosimpy
        from libcosimpy import CosimExecution  # noqa: F401 - loads libcosimc
    except (ImportError, OSError) as e:
        raise PeerUnavailable(f"libcosimpy does not import: {e} (pip install libcosimpy, or "
                              "pip install -e '.[peers]')") from e
    return libcosimpy


# ---------------------------------------------------------------------------- running
def _split(name: str) -> tuple[str, str]:
    comp, _, var = name.partition(".")
    if not comp or not var:
        raise ValueError(f"{name!r} is not '<component>.<variable>'")
    return comp, var


def _connections(connections) -> list[tuple[str, str, str, str]]:
    out = []
    for c in connections:
        a, _, b = (s.strip() for s in c.partition("->"))
        out.append((*_split(a), *_split(b)))
    return out


def _md_types(md_bytes: bytes) -> dict[str, str]:
    import xml.etree.ElementTree as ET
    md = ET.fromstring(md_bytes)
    return {sv.get("name"): next(iter(sv)).tag for sv in md.iter("ScalarVariable")}


def _fmu_types(path) -> dict[str, str]:
    import zipfile
    with zipfile.ZipFile(path) as z:
        return _md_types(z.read("modelDescription.xml"))


def _ssp_types(ssp) -> dict[str, dict[str, str]]:
    """Component -> variable -> type, from the modelDescription.xml of each FMU in `ssp`."""
    import io
    import xml.etree.ElementTree as ET
    import zipfile

    out = {}
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        for el in root.iter():
            if el.tag.endswith("}Component") and el.get("source"):
                with zipfile.ZipFile(io.BytesIO(zf.read(el.get("source")))) as fz:
                    out[el.get("name")] = _md_types(fz.read("modelDescription.xml"))
    return out


def read_experiment(path) -> dict:
    """Start, stop and step of an SSP archive written by :func:`gearfmu.cosim.write_ssp`:
    ``{"start": float, "stop": float or None, "step": float or None}``, the step from the
    OSP ``FixedStepAlgorithm`` annotation of ``DefaultExperiment``. For hosts whose API
    needs the step as an argument (Ecos: ``EcosSimulation(step_size, ssp_path=...)``)."""
    import xml.etree.ElementTree as ET
    import zipfile

    ssd, ssc = ("{http://ssp-standard.org/SSP1/SystemStructureDescription}",
                "{http://ssp-standard.org/SSP1/SystemStructureCommon}")
    osp = "{http://opensimulationplatform.com/SSP/OSPAnnotations}"
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    out = {"start": 0.0, "stop": None, "step": None}
    de = root.find(f"{ssd}DefaultExperiment")
    if de is not None:
        out["start"] = float(de.get("startTime", 0.0))
        if de.get("stopTime") is not None:
            out["stop"] = float(de.get("stopTime"))
        fs = de.find(f"{ssd}Annotations/{ssc}Annotation[@type='com.opensimulationplatform']/"
                     f"{osp}Algorithm/{osp}FixedStepAlgorithm")
        if fs is not None:
            out["step"] = float(fs.get("baseStepSize"))
    return out


def _typed(vtype: str, value):
    if vtype == "Real":
        return float(value)
    if vtype in ("Integer", "Enumeration"):
        return int(value)
    if vtype == "Boolean":
        return bool(value)
    return str(value)


def _steps(spec, start, stop, step) -> int:
    if spec.get("steps") is not None:
        return int(spec["steps"])
    if stop is None:
        raise ValueError("give 'steps' (the system has no stop time)")
    return round((stop - start) / step)


def run(spec: dict) -> dict:
    """Run `spec` (see the module docstring) in this process.

    Returns
    -------
    dict
        ``{"engine", "route", "time": end time [s], "steps": macro steps taken,
        "values": {name: value}, "initialized": bool, "stepped": bool,
        "first_step_time": seconds of the first macro step (libcosim initialises the FMUs
        in it; the FMUs' numba kernels are loaded in it), "wall_time": seconds of the
        other steps}``
    """
    engine = spec["engine"]
    if engine == "libcosim":
        return _run_libcosim(spec)
    if engine == "ecos":
        return _run_ecos(spec)
    raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")


def _run_libcosim(spec: dict) -> dict:
    setup_libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(getattr(CosimLogLevel, spec.get("log_level", "warning").upper()))
    route = spec.get("route", "api")
    start, stop, step = 0.0, None, spec.get("step")
    keep = []  # the slaves must outlive the execution
    if route == "api":
        start = float(spec.get("start", 0.0))
        if step is None:
            raise ValueError("the api route needs a step")
        ex = CosimExecution.from_step_size(round(step * 1e9))
        index = {}
        for c in spec["components"]:
            s = CosimLocalSlave(fmu_path=os.fspath(Path(c["path"]).resolve()),
                                instance_name=c["name"])
            keep.append(s)
            index[c["name"]] = ex.add_local_slave(s)
    elif route == "ssp":
        e = read_experiment(spec["ssp"])
        start, stop = e["start"], e["stop"]
        if step is None:
            ex = CosimExecution.from_ssp_file(os.fspath(spec["ssp"]))
            step = e["step"]
        else:
            ex = CosimExecution.from_ssp_file(os.fspath(spec["ssp"]), step_size=round(step * 1e9))
        index = {i.name.decode(): i.index for i in ex.slave_infos()}
    elif route == "osp":
        import xml.etree.ElementTree as ET
        root = ET.parse(spec["osp"]).getroot()
        ns = {"o": root.tag[1:].split("}")[0]} if root.tag.startswith("{") else {"o": ""}
        start = float(root.findtext("o:StartTime", "0", ns))
        end = root.findtext("o:EndTime", None, ns)
        stop = float(end) if end is not None else None
        step = float(root.findtext("o:BaseStepSize", None, ns))
        ex = CosimExecution.from_osp_config_file(os.fspath(spec["osp"]))
        index = {i.name.decode(): i.index for i in ex.slave_infos()}
    else:
        raise ValueError(f"route must be api, ssp or osp, got {route!r}")
    variables = {name: {v.name.decode(): v for v in ex.slave_variables(i)}
                 for name, i in index.items()}

    def var(comp, vname):
        try:
            return variables[comp][vname]
        except KeyError:
            raise KeyError(f"libcosim has no variable {comp}.{vname}") from None

    if route == "api":
        setters = {0: ex.real_initial_value, 1: ex.integer_initial_value,
                   2: ex.string_initial_value, 3: ex.boolean_initial_value}
        typed = {0: float, 1: int, 2: str, 3: bool}
        for c in spec["components"]:
            for pname, value in c.get("parameters", {}).items():
                v = var(c["name"], pname)
                if not setters[v.type](index[c["name"]], v.reference, typed[v.type](value)):
                    raise RuntimeError(f"libcosim refused {c['name']}.{pname} = {value!r}")
        connect = {0: ex.connect_real_variables, 1: ex.connect_integer_variables,
                   2: ex.connect_string_variables, 3: ex.connect_boolean_variables}
        for sc, sv, tc, tv in _connections(spec.get("connections", ())):
            a, b = var(sc, sv), var(tc, tv)
            # libcosimpy 0.0.6 returns the C status here (0: success), not a bool
            if connect[a.type](index[sc], a.reference, index[tc], b.reference) != 0:
                from libcosimpy._internal import get_last_error_message
                raise RuntimeError(f"libcosim refused the connection {sc}.{sv} -> {tc}.{tv}: "
                                   f"{get_last_error_message()}")
    obs = CosimObserver.create_last_value()
    n = _steps(spec, start, stop, step)
    late = spec.get("observe") == "last" and n > 1
    if not late:
        ex.add_observer(obs)
    # libcosim initialises the FMUs in the first step() call: timed apart
    w0 = _time.perf_counter()
    ok = ex.step(1) if n > 1 else True
    w1 = _time.perf_counter()
    rest = n - 1 if n > 1 else n
    if late:  # the last-value observer reads every variable of every FMU after each step
        if rest > 1:
            ok = ex.step(rest - 1) and ok
        ex.add_observer(obs)
        ok = ex.step(1) and ok
    else:
        ok = ex.step(rest) and ok
    wall = _time.perf_counter() - w1
    first = w1 - w0
    t_end = ex.status().current_time * 1e-9
    getters = {0: obs.last_real_values, 1: obs.last_integer_values,
               2: obs.last_string_values, 3: obs.last_boolean_values}
    values = {}
    for name in spec.get("read", ()):
        comp, vname = _split(name)
        v = var(comp, vname)
        val = getters[v.type](index[comp], [v.reference])[0]
        values[name] = val.decode() if isinstance(val, bytes) else val
    return {"engine": "libcosim", "route": route, "time": t_end, "steps": n, "values": values,
            "initialized": True, "stepped": bool(ok), "first_step_time": first,
            "wall_time": wall}


def _run_ecos(spec: dict) -> dict:
    setup_ecos()
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure

    EcosLib.set_log_level(spec.get("log_level", "warning"))
    route = spec.get("route", "api")
    proxy = bool(spec.get("proxy", False))
    if proxy and ecos_proxy_problem():
        raise RuntimeError(ecos_proxy_problem())
    start, stop, step = 0.0, None, spec.get("step")
    pset = spec.get("parameter_set")
    types: dict[str, dict[str, str]] = {}
    if route == "api":
        start = float(spec.get("start", 0.0))
        if step is None:
            raise ValueError("the api route needs a step")
        structure = EcosSimulationStructure()
        params = {}
        for c in spec["components"]:
            path = os.fspath(Path(c["path"]).resolve())
            types[c["name"]] = _fmu_types(path)
            uri = f"proxyfmu://localhost?file={path}" if proxy else path
            structure.add_model(c["name"], uri)
            for pname, value in c.get("parameters", {}).items():
                params[f"{c['name']}::{pname}"] = _typed(types[c["name"]][pname], value)
        for sc, sv, tc, tv in _connections(spec.get("connections", ())):
            kind = types[sc][sv]
            make = {"Real": structure.make_real_connection,
                    "Integer": structure.make_int_connection,
                    "Boolean": structure.make_bool_connection,
                    "String": structure.make_string_connection}[kind]
            make(f"{sc}::{sv}", f"{tc}::{tv}")
        if params:
            pset = pset or "gearfmu"
            structure.add_parameter_set(pset, params)
        sim = EcosSimulation(step_size=step, structure=structure)
    elif route == "ssp":
        import xml.etree.ElementTree as ET
        import zipfile

        if proxy:
            raise ValueError("the Ecos ssp route loads the FMUs itself (no proxy option)")
        e = read_experiment(spec["ssp"])
        start, stop = e["start"], e["stop"]
        step = e["step"] if step is None else step
        if step is None:
            raise ValueError(f"{spec['ssp']} has no step (OSP FixedStepAlgorithm annotation)")
        if pset is None:
            with zipfile.ZipFile(spec["ssp"]) as zf:
                pset = ET.fromstring(zf.read("SystemStructure.ssd")).get("name")
        sim = EcosSimulation(step_size=step, ssp_path=os.fspath(spec["ssp"]))
        types = _ssp_types(spec["ssp"])
    else:
        raise ValueError(f"route must be api or ssp for Ecos, got {route!r}")
    try:
        initialized = bool(sim.init(start, parameter_set=pset))
        n = _steps(spec, start, stop, step)
        w0 = _time.perf_counter()
        t_end = sim.step(1) if n > 1 else None
        w1 = _time.perf_counter()
        t_end = sim.step(n - 1 if n > 1 else n)
        wall = _time.perf_counter() - w1
        first = w1 - w0
        values = {}
        for name in spec.get("read", ()):
            comp, vname = _split(name)
            kind = types[comp][vname]
            get = {"Real": sim.get_real, "Integer": sim.get_integer,
                   "Boolean": sim.get_bool, "String": sim.get_string}[kind]
            values[name] = get(f"{comp}::{vname}")
        sim.terminate()
    finally:
        sim.free()
    return {"engine": "ecos", "route": route, "time": t_end, "steps": n, "values": values,
            "initialized": initialized, "stepped": True, "first_step_time": first,
            "wall_time": wall}


def run_subprocess(spec: dict | list, *, timeout: float = 600.0, env: dict | None = None,
                   cwd=None) -> tuple[int, dict | list | None, str]:
    """Run `spec` in a child Python that runs this file (see :func:`run`); a list of
    specs runs one after another in the same child.

    The child does not import the gearfmu package (this file needs only the standard library
    and the engines), as in a user's host that has only the engine: an FMU then never sees
    a gearfmu of another version already imported.

    Returns
    -------
    (returncode, result, output)
        `result`: the result dict, None when the child did not report one (crashed,
        aborted, failed); for a list of specs, the list of results reported. `output`: the
        child's stdout and stderr (the engines' and the FMUs' messages).

    `cwd`: the child's working directory (Ecos's proxyfmu writes ``logs/<instance>.txt``
    there); relative paths in `spec` are relative to it.
    """
    code = ("import runpy, sys; sys.argv = ['gearfmu-peers'] + sys.argv[1:]; "
            f"runpy.run_path({str(Path(__file__).resolve())!r}, run_name='__main__')")
    p = subprocess.run([sys.executable, "-c", code, "run", "-"],
                       input=json.dumps(spec, default=os.fspath), capture_output=True,
                       text=True, timeout=timeout, env=child_environment(env), cwd=cwd)
    out = p.stdout + p.stderr
    results = [json.loads(line[len(RESULT_MARK):]) for line in p.stdout.splitlines()
               if line.startswith(RESULT_MARK)]
    if not isinstance(spec, list):
        return p.returncode, (results[0] if results else None), out
    return p.returncode, results, out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m gearfmu.peers",
                                 description="gearfmu's FMUs in libcosim and Ecos")
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run a JSON spec (file or - for stdin); prints "
                       f"'{RESULT_MARK.strip()} {{json}}'")
    r.add_argument("spec")
    sub.add_parser("env", help="print the shell line that puts libtbb.so.12 on "
                   "LD_LIBRARY_PATH (for the ecos command line and proxyfmu)")
    a = ap.parse_args(argv)
    if a.cmd == "env":
        d = tbb_library_dir()
        if d is None:
            print("libtbb.so.12 not found: pip install tbb", file=sys.stderr)
            return 1
        print(f"export LD_LIBRARY_PATH={child_environment()['LD_LIBRARY_PATH']}")
        return 0
    text = sys.stdin.read() if a.spec == "-" else Path(a.spec).read_text()
    spec = json.loads(text)
    for one in (spec if isinstance(spec, list) else [spec]):  # a list: one after another
        res = run(one)
        sys.stdout.flush()
        print(RESULT_MARK + json.dumps(res), flush=True)
    return 0


def _main_and_exit():
    """Run :func:`main` and end with ``os._exit`` after flushing: processes that loaded
    pythonfmu FMUs could abort in interpreter finalisation (see gearfmu.fmi.process, whose
    :func:`~gearfmu.fmi.process.run_and_exit` this mirrors without importing gearfmu)."""
    import traceback
    try:
        status = main()
    except SystemExit as e:
        status = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:  # noqa: BLE001 - report and exit non-zero
        traceback.print_exc()
        status = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001
            pass
    os._exit(int(status or 0) & 0xFF)


if __name__ == "__main__":
    _main_and_exit()

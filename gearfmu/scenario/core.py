"""Scenario files: a co-simulated (or directly integrated) system and its run, in TOML.

A scenario names the FMUs, their parameters, the connections, the run and the analyses.
All quantities are SI (s, m, N, N m, rad, rad/s). Example::

    name = "nominal"                       # results/<name>/ ; default: the file's stem
    description = "six-DOF gear pair driven by a motor, loaded by a brake"
    mode = "cosim"                         # or "direct": same system, monolithic kernels
    main = "gear"                          # default record = its outputs and Real inputs
    # top-level keys must come before the first [table]:
    connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega",
                   "load.M -> gear.M2", "gear.omega2 -> load.omega"]

    [fmus.gear]
    path = "GearPair6.fmu"                 # relative to this file, or to --fmu-dir
    [fmus.gear.parameters]
    k_g = 1.0e8

    [fmus.motor]
    path = "Motor.fmu"
    parameters = { M0 = 10.0 }

    [fmus.load]
    path = "Load.fmu"

    [run]
    start = 0.0
    stop = 0.2
    step = 1.0e-5
    algorithm = "gauss-seidel"             # or "jacobi"
    record = ["gear.u1", "gear.v1"]        # default: outputs + Real inputs of `main`
    transient = 0.1                        # seconds not recorded
    max_rejections = 4                     # halvings of a step after fmi2Discard
    checkpoint_interval = 32               # macro steps between rollback checkpoints
    record_every = 1                       # record every n-th communication point
    compiled_loop = "auto"                 # or "on" / "off": the master's loop in C

    [analyses.poincare]                    # placeholders for the analysis code
    [analyses.spectrum]
    [analyses.orbit]

    [sweep]                                # executed by the sweep code
    parameter = "motor.Omega"
    start = 0.5
    stop = 3.0
    num = 26                               # or: values = [0.5, 1.0, 1.5]
    direction = "both"                     # "up", "down" or "both" (default)
    continuation = true

Connections may also be written as ``[[connections]]`` tables with ``from``/``to`` keys.

Every problem is a :class:`ScenarioError` whose message starts with the file, the key
(dotted TOML path, e.g. ``fmus.gear.parameters.k_g`` or ``connections[2]``) and the reason;
the subclass says which kind: :class:`ScenarioSyntaxError`, :class:`UnknownKeyError` (with
a did-you-mean), :class:`MissingKeyError`, :class:`ScenarioTypeError`,
:class:`ScenarioValueError`, :class:`MissingFMUError`, :class:`UnknownVariableError`
(checked against the FMU's modelDescription), :class:`CausalityError`.

:func:`run_scenario` runs a cosim scenario and writes ``timeseries.csv`` and
``summary.json``; :func:`export_ssp` writes the system as an SSP 1.0 archive.


This module is the scenario API in one place; the code is in :mod:`.types` (errors and the
loaded scenario's data), :mod:`.load` (the loader) and :mod:`.run` (the runner, the output
folder, the SSP export).
"""
from gearfmu.scenario.types import (ANALYSES, MODES, SWEEP_DIRECTIONS, CausalityError, FMUEntry,
                                    MissingFMUError, MissingKeyError, RunConfig, Scenario,
                                    ScenarioError, ScenarioSyntaxError, ScenarioTypeError,
                                    ScenarioValueError, SweepConfig, UnknownKeyError,
                                    UnknownVariableError)
from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.run import (Result, check_ssp_output, export_ssp, prepare_output,
                                  run_scenario, scenario_fingerprint)

__all__ = [
    "Scenario", "FMUEntry", "RunConfig", "SweepConfig", "Result",
    "load_scenario", "run_scenario", "export_ssp", "prepare_output", "check_ssp_output",
    "scenario_fingerprint",
    "ScenarioError", "ScenarioSyntaxError", "UnknownKeyError", "MissingKeyError",
    "ScenarioTypeError", "ScenarioValueError", "MissingFMUError", "UnknownVariableError",
    "CausalityError", "MODES", "ANALYSES", "SWEEP_DIRECTIONS",
]

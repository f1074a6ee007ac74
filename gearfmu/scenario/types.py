"""The scenario's types: its error classes (file, key, reason), the data of a loaded scenario (FMUEntry, RunConfig, SweepConfig, Scenario), the Result of a run and the format's constants."""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from gearfmu.cosim.master import ComponentSpec, MasterOptions, System
from gearfmu.errors import GearfmuError

MODES = ("cosim", "direct")
ANALYSES = ("poincare", "spectrum", "orbit", "mesh_force", "campbell", "frequency_response",
            "stages")
SWEEP_DIRECTIONS = ("up", "down", "both")

TOP_KEYS = ("name", "description", "mode", "main", "fmus", "connections", "run", "analyses",
             "sweep")
FMU_KEYS = ("path", "model", "fmi", "parameters", "geometry")
RUN_KEYS = ("start", "stop", "step", "algorithm", "record", "transient", "max_rejections",
             "checkpoint_interval",
             "record_every", "compiled_loop") + (
    # strong coupling (MasterOptions fields of the same names; docs/coupling.md)
    "coupling", "extrapolation", "extrapolation_order", "accelerator", "relaxation",
    "iqn_reuse", "coupling_tolerance", "max_iterations", "on_no_convergence", "step_control",
    "step_tolerance", "step_min", "step_max", "iteration_order", "iterate_slopes")
SWEEP_KEYS = ("parameter", "values", "start", "stop", "num", "direction", "continuation",
               "transient", "points")
CONNECTION_KEYS = ("from", "to")
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
COMPONENT_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


# ---------------------------------------------------------------------- errors
class ScenarioError(GearfmuError, ValueError):
    """A scenario file is wrong.

    Attributes
    ----------
    file : pathlib.Path
        The scenario file.
    key : str
        Dotted TOML path of the offending entry (``"run.step"``, ``"connections[1]"``).
    reason : str
        What is wrong and, where possible, what would be right.
    """

    def __init__(self, file, key: str, reason: str):
        self.file = Path(file)
        self.key = key
        self.reason = reason
        super().__init__(f"{os.fspath(file)}: {key}: {reason}")


class ScenarioSyntaxError(ScenarioError):
    """The file is not valid TOML (the key is the line/column)."""


class UnknownKeyError(ScenarioError):
    """A key that the scenario format does not have (the reason suggests close names)."""


class MissingKeyError(ScenarioError):
    """A required key is absent."""


class ScenarioTypeError(ScenarioError, TypeError):
    """A value has the wrong type (e.g. a string where a number is needed)."""


class ScenarioValueError(ScenarioError):
    """A value is out of range or malformed."""


class MissingFMUError(ScenarioError):
    """An FMU file is not found (the reason lists where it was looked for)."""


class UnknownVariableError(ScenarioError):
    """A component, port or variable that is not in the system / the FMU's modelDescription."""


class CausalityError(ScenarioError):
    """A connection or parameter uses a variable of the wrong causality."""


KIND_TO_ERROR = {"unknown": UnknownVariableError, "causality": CausalityError,
                  "type": ScenarioTypeError, "value": ScenarioValueError}


# ---------------------------------------------------------------------- data
@dataclass(frozen=True)
class FMUEntry:
    """One ``[fmus.<name>]`` table.

    Attributes
    ----------
    name : str
        Instance name in the system.
    path : pathlib.Path or None
        Absolute FMU path (None only in ``mode = "direct"`` when the file does not exist).
    declared_path : str or None
        The ``path`` as written.
    model : str or None
        Model name: the FMU's ``modelName``, else the ``model`` key, else the file stem.
    parameters : dict
        Variable name -> value (converted to the variable's type when the FMU is known).
    """

    name: str
    path: Path | None
    declared_path: str | None
    model: str | None
    parameters: Mapping = field(default_factory=dict)


@dataclass(frozen=True)
class RunConfig:
    """The ``[run]`` table (times in s)."""

    stop: float
    step: float
    start: float = 0.0
    algorithm: str = "gauss-seidel"
    record: tuple = ()
    transient: float = 0.0
    max_rejections: int = 4
    record_every: int = 1
    checkpoint_interval: int = 32
    compiled_loop: str = "auto"     #: MasterOptions.compiled_loop (does not change results)
    #: the strong-coupling keys given in the file, ``((key, value), ...)`` sorted by key
    #: (MasterOptions fields; empty: today's explicit zero-order hold)
    coupling_options: tuple = ()


@dataclass(frozen=True)
class SweepConfig:
    """The ``[sweep]`` table (validated here, executed by the sweep code).

    Attributes
    ----------
    parameter : str
        FMU-qualified parameter (``"motor.Omega"``).
    values : tuple of float
        The values, ascending.
    direction : {"up", "down", "both"}
        Default "both" (as :class:`gearfmu.sweep.SweepSpec`).
    continuation : bool
        Start each point from the previous point's final state.
    """

    parameter: str
    values: tuple
    direction: str = "both"
    continuation: bool = True
    transient: int = 300        #: forcing periods simulated and discarded at each value
    points: int = 100           #: Poincare points kept at each value

    def sequence(self) -> tuple:
        """The values in execution order: ascending (up), descending (down), or ascending
        then descending without repeating the turning point (both)."""
        up = tuple(self.values)
        if self.direction == "up":
            return up
        if self.direction == "down":
            return up[::-1]
        return up + up[-2::-1]


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario (see the module docstring for the format)."""

    file: Path
    name: str
    description: str
    mode: str
    main: str
    fmus: Mapping
    connections: tuple
    run: RunConfig
    analyses: Mapping
    sweep: SweepConfig | None = None

    def component_specs(self) -> list[ComponentSpec]:
        """The FMUs as :class:`~gearfmu.cosim.ComponentSpec` (all FMU files must exist)."""
        out = []
        for e in self.fmus.values():
            if e.path is None:
                raise MissingFMUError(self.file, f"fmus.{e.name}.path",
                                      "this FMU file was not found; it is needed to co-simulate "
                                      "or export the scenario")
            out.append(ComponentSpec(e.name, e.path, dict(e.parameters)))
        return out

    def master_options(self, **overrides) -> MasterOptions:
        """:class:`~gearfmu.cosim.MasterOptions` from ``[run]`` (keyword overrides allowed)."""
        r = self.run
        kw = dict(step=r.step, algorithm=r.algorithm, start=r.start, stop=r.stop,
                  max_rejections=r.max_rejections, checkpoint_interval=r.checkpoint_interval,
                  compiled_loop=r.compiled_loop)
        kw.update(dict(r.coupling_options))
        kw.update(overrides)
        return MasterOptions(**kw)

    def system(self, *, unzip_dir=None, **overrides) -> System:
        """A (not yet initialised) :class:`~gearfmu.cosim.System` of this scenario."""
        return System(self.component_specs(), self.connections,
                      options=self.master_options(**overrides), unzip_dir=unzip_dir)


#: recorded samples an analysis needs at least (spectrum: a uniform grid of 8, the
#: section interpolation: 4)
MIN_SAMPLES = {"spectrum": 8, "poincare": 4, "orbit": 2, "mesh_force": 2, "stages": 8}
#: at most this many communication steps per run (``step = 1e-300`` fails at load)
MAX_STEPS = 1e9
#: a step must be at least this many ulps of the largest time of the run
RESOLUTION = 1e6


@dataclass
class Result:
    """What a run produced.

    Attributes
    ----------
    scenario : Scenario
    time : numpy.ndarray
        Sample times [s] (after the transient).
    values : dict
        FMU-qualified name -> samples.
    summary : dict
        Run facts (and, after the analyses, their figures) as written to ``summary.json``.
    out_dir : pathlib.Path or None
    files : list of pathlib.Path
        The files this run wrote into `out_dir`.
    """

    scenario: Scenario
    time: np.ndarray
    values: dict
    summary: dict
    out_dir: Path | None = None
    files: list = field(default_factory=list)  #: the files this run wrote

    def __getitem__(self, name: str) -> np.ndarray:
        return self.values[name]

    @property
    def names(self) -> tuple:
        return tuple(self.values)

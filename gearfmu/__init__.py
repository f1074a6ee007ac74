"""gearfmu: geared rotor-bearing models on oil journal bearings, as FMI co-simulation components.

Physics after Theodossiades & Natsiavas, J. Sound Vib. 243(4) (2001) 721-745 (the conventions,
the corrections to the paper's formulas and the parameter set: ``docs/physics.md``).

The curated API (imported on first use, so that ``import gearfmu`` stays light)::

    from gearfmu import GearPairParams, GearPair6, GearPair5, JournalBearing, System, run_scenario

Layers, bottom up (``docs/architecture.md``): :mod:`gearfmu.physics` (parameters, bearing,
mesh, gear-pair models, flexible train), :mod:`gearfmu.integrate` (DOP853 with exactly
restorable state), :mod:`gearfmu.postprocess` (orbits, spectra, sections, classification,
plots), :mod:`gearfmu.analysis` (linearised stability, shooting, continuation, frequency
response, shooting through FMI), :mod:`gearfmu.sweep`, :mod:`gearfmu.fmi` (the FMU toolkit;
the FMU definitions are :mod:`gearfmu.fmus`), :mod:`gearfmu.cosim` (the master, for any FMU),
:mod:`gearfmu.scenario` (TOML scenarios), :mod:`gearfmu.report` (the reproduction of the
study), :mod:`gearfmu.cli`.
"""
__version__ = "0.1.0"

import os as _os

#: the BLAS/OpenMP thread settings of the environment this process started with (the ones its
#: BLAS was initialised with; dask's nannies, for one, set OMP_NUM_THREADS=1 and friends in
#: os.environ later). The native build's compile child gets these, so that the matrices it
#: freezes into an FMU (the train's CMS reduction, its static state) are rounded as this
#: process rounds them: gearfmu.fmi.native.compile._compile_in_child.
BLAS_ENV_AT_IMPORT = {k: _os.environ.get(k) for k in (
    "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS", "GOTO_NUM_THREADS")}
del _os

#: public name -> module that defines it
_API = {
    "GearPairParams": "gearfmu.physics.params",
    "TorqueLaw": "gearfmu.physics.params",
    "Normalisation": "gearfmu.physics.params",
    "JournalBearing": "gearfmu.physics.bearing",
    "GearMesh": "gearfmu.physics.mesh",
    "GearPair6": "gearfmu.models.gearpair",
    "GearPair5": "gearfmu.models.gearpair",
    "LinearBearing": "gearfmu.models.gearpair",
    "Solution": "gearfmu.models.gearpair",
    "TrainParams": "gearfmu.models.train",
    "ReducedTrain": "gearfmu.models.train",
    "CompleteTrain": "gearfmu.models.train",
    "Integrator": "gearfmu.integrate",
    "Event": "gearfmu.integrate",
    "System": "gearfmu.cosim",
    "MasterOptions": "gearfmu.cosim",
    "Connection": "gearfmu.cosim",
    "load_scenario": "gearfmu.scenario.core",
    "run_scenario": "gearfmu.scenario.core",
    "export_ssp": "gearfmu.scenario.core",
    "ScenarioError": "gearfmu.scenario.core",
    "shipped_scenarios": "gearfmu.scenario.catalog",
    "campbell": "gearfmu.analysis",
    "onset_speed": "gearfmu.analysis",
    "shoot": "gearfmu.analysis",
    "continue_orbit": "gearfmu.analysis",
    "frequency_response": "gearfmu.analysis",
    "run_sweep": "gearfmu.sweep",
    "build_fmu": "gearfmu.fmi.build",
    "build_all": "gearfmu.fmi.build",
    "fmu_path": "gearfmu.fmi.build",
    "GearfmuError": "gearfmu.errors",
    "ParameterError": "gearfmu.errors",
    "BearingContactError": "gearfmu.errors",
    "IntegrationError": "gearfmu.errors",
}
__all__ = ["__version__", *_API]   # lazy_api: for subpackages (gearfmu.fmi)


def lazy_api(module: str, api: dict, namespace: dict):
    """The module ``__getattr__`` and ``__dir__`` of a curated API imported on first use
    (PEP 562): ``api`` maps a public name to the module that defines it; a name is imported
    when first read and then kept in ``namespace`` (the package's globals)."""
    def __getattr__(name):
        mod = api.get(name)
        if mod is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        import importlib
        value = getattr(importlib.import_module(mod), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(api))

    return __getattr__, __dir__


__getattr__, __dir__ = lazy_api(__name__, _API, globals())

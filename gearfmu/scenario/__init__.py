"""Scenarios: TOML files that describe a system (FMUs, or the direct models), a run, analyses
and optionally a sweep (:mod:`.core`: loader, runner, SSP export; :mod:`.analyses`: the
analyses of a run's record; :mod:`.direct`: the direct (monolithic) runner; :mod:`.sweep`: sweep
points of co-simulated systems; :mod:`.options`: the options of the analysis commands)."""
from gearfmu.scenario.core import *  # noqa: F401,F403
from gearfmu.scenario.core import __all__  # noqa: F401

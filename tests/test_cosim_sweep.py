"""Sweeps of a co-simulated drivetrain (gearfmu.scenario.sweep.CosimPoint): continuation
across points through serialized FMU states, and fresh starts without it. Exactness: a
continued sweep's second point equals running the same system on, with the parameter
changed, in one process (same FMUs, same steps)."""
import math

import numpy as np
import pytest

from gearfmu.scenario.load import load_scenario
from gearfmu.scenario.sweep import run_scenario_sweep

W0 = 4176.36358875631
OM = 0.15 * W0
TM = 2 * math.pi / (32 * OM)


def _scenario(tmp, fmu_dir, continuation):
    p = tmp / f"sweep-{continuation}.toml"
    p.write_text(f'''
name = "cosim-sweep"
mode = "cosim"
main = "gear"
connections = ["motor.M -> gear.M1", "gear.omega1 -> motor.omega", "load.M -> gear.M2", "gear.omega2 -> load.omega"]
[fmus.gear]
path = "GearPair6.fmu"
parameters = {{ omega1_start = {OM!r} }}
[fmus.motor]
path = "Motor.fmu"
parameters = {{ law = 1, M0 = 10.571394630814554 }}
[fmus.load]
path = "Load.fmu"
parameters = {{ M20 = 21.142789261629108, a = 0.0 }}
[run]
stop = {10 * TM!r}
step = {TM / 16!r}
[sweep]
parameter = "motor.M0"
values = [10.0, 10.5714, 11.0]
direction = "up"
continuation = {"true" if continuation else "false"}
transient = 10
points = 12
''')
    return p


@pytest.fixture(scope="module")
def fmu_dir(fmu_path):
    for name in ("GearPair6", "Motor", "Load"):
        path = fmu_path(name)
    return path.parent


@pytest.mark.parametrize("continuation", [True, False])
def test_cosim_sweep_runs_with_and_without_continuation(tmp_path, fmu_dir, continuation):
    sc = load_scenario(_scenario(tmp_path, fmu_dir, continuation), fmu_dir=fmu_dir)
    res = run_scenario_sweep(sc, tmp_path / "out", scheduler="synchronous", progress=False,
                             fmu_dir=fmu_dir)
    assert res.complete and res.n_failed == 0
    recs = sorted(res.records, key=lambda r: r.value)
    ends = [r.result["time_end"] for r in recs]
    span = 22 * TM
    if continuation:      # each point continues from the previous one's serialized state
        np.testing.assert_allclose(ends, [span, 2 * span, 3 * span], rtol=1e-9)
    else:
        np.testing.assert_allclose(ends, [span] * 3, rtol=1e-9)
    for r in recs:
        assert r.points.shape[1] == 4 and len(r.points) >= 10
    # a larger driving torque than the load's accelerates the drivetrain (free rotation)
    om = [r.result["mean_omega1"] for r in recs]
    assert om[2] > om[0]


def test_continued_point_equals_one_process_run(tmp_path, fmu_dir):
    """The second point of a continued sweep (state serialized, restored in a new system)
    equals running on in one system with the parameter changed there: bit for bit."""
    from gearfmu.cosim.master import System
    sc = load_scenario(_scenario(tmp_path, fmu_dir, True), fmu_dir=fmu_dir)
    res = run_scenario_sweep(sc, tmp_path / "out", scheduler="synchronous", progress=False,
                             fmu_dir=fmu_dir)
    second = sorted(res.records, key=lambda r: r.value)[1].result
    specs = sc.component_specs()
    for sp in specs:
        if sp.name == "motor":
            sp.parameters["M0"] = 10.0
    with System(specs, sc.connections, options=sc.master_options(stop=None)) as s:
        s.step_to(22 * TM)
        s.set_value("motor.M0", 10.5714)
        t0 = s.time
        rec = s.recorder(["gear.u1", "gear.v1", "gear.omega1"], start_time=t0 + 10 * TM)
        s.step_to(t0 + 22 * TM)
        ecc = float(np.hypot(rec["gear.u1"], rec["gear.v1"]).max() / 76.2e-6)
        om = float(np.mean(rec["gear.omega1"]))
    assert second["max_eccentricity1"] == ecc and second["mean_omega1"] == om

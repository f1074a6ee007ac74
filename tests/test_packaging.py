"""The package as a user installs it: a wheel (not editable) in a fresh venv runs the main job
and the shipped scenarios from an empty folder; shipped scenarios by name; reproducible FMU
builds; one version source. (Exactness of packaging: each assertion is a file or an exit
status a user would meet.)"""
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import gearfmu
from gearfmu.scenario.catalog import resolve_scenario, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_of_the_tree_is_listed_for_the_wheel():
    """setuptools takes the explicit package list of pyproject.toml (fmus/ and scenarios/ are
    mapped into it): a new subpackage missing there would be missing from the wheel."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "gearfmu").rglob("__init__.py")}
    found |= {"gearfmu.fmus", "gearfmu.scenarios", "gearfmu.scenarios.paper"}
    assert found <= listed, sorted(found - listed)


def test_one_version_source():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in meta and meta["dynamic"] == ["version"]
    from importlib.metadata import version
    assert version("gearfmu") == gearfmu.__version__
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_shipped_scenarios_by_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                 # nothing here: the names come from the package
    names = shipped_scenarios()
    assert {"nominal", "whirl", "flexible-train", "paper/fig5", "paper/table1"} <= set(names)
    assert resolve_scenario("whirl") == names["whirl"]
    assert resolve_scenario("fig5") == names["paper/fig5"] == resolve_scenario("paper/fig5.toml")
    from gearfmu.scenario.types import ScenarioError
    with pytest.raises(ScenarioError) as e:
        resolve_scenario("no-such-scenario")
    assert e.value.key == "(file)" and "whirl" in e.value.reason


def test_fmu_builds_are_reproducible(tmp_path):
    """Two builds of one definition from the same sources are the same bytes (the GUID comes
    from the content, the zip entries carry a fixed time); another definition has another GUID."""
    from gearfmu.fmi.build import build_fmu
    a = build_fmu("Load", tmp_path / "a")
    b = build_fmu("Load", tmp_path / "b")
    assert a.read_bytes() == b.read_bytes()
    m = build_fmu("Motor", tmp_path / "a")

    def guid(p):
        import re
        xml = zipfile.ZipFile(p).read("modelDescription.xml").decode()
        return re.search(r'guid="([^"]+)"', xml).group(1)
    assert guid(a) != guid(m) and len(guid(a)) == 38


@pytest.mark.slow
def test_wheel_in_a_fresh_venv_runs_from_an_empty_folder(tmp_path):
    """pip wheel . -> a new venv -> from an empty folder: gearfmu demo (builds the FMUs it
    needs into ./fmus, runs the nominal scenario), gearfmu run whirl, gearfmu train-modes
    flexible-train; gearfmu.fmu_path("Load") builds into the user's cache; gearfmu build
    NAME... --out DIR."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(ROOT)], check=True, capture_output=True)
    whl = next(wheels.glob("gearfmu-*.whl"))
    names = zipfile.ZipFile(whl).namelist()
    assert "gearfmu/fmus/GearPair6.py" in names and "gearfmu/scenarios/nominal.toml" in names
    assert "gearfmu/scenarios/paper/fig5.toml" in names
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    # the dependencies as this environment has them (no network needed beyond the index)
    subprocess.run([str(py), "-m", "pip", "install", "-q", str(whl)], check=True,
                   capture_output=True)
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    gf = str(venv / "bin" / "gearfmu")
    for cmd in (["demo"], ["run", "whirl", "--no-progress"], ["train-modes", "flexible-train"]):
        r = subprocess.run([gf, *cmd], cwd=work, env=env, capture_output=True, text=True,
                           timeout=900)
        assert r.returncode == 0, (cmd, r.stdout[-2000:], r.stderr[-2000:])
        assert "source differs" not in r.stdout + r.stderr
    assert (work / "results" / "nominal" / "summary.json").is_file()
    assert (work / "results" / "nominal" / "orbit.png").is_file()
    assert (work / "results" / "whirl" / "timeseries.csv").is_file()
    assert (work / "results" / "train-modes" / "modes.csv").is_file()
    assert {p.name for p in (work / "fmus").glob("*.fmu")} >= {"GearPair6.fmu", "Motor.fmu", "Load.fmu"}
    assert "documentation/index.html" in zipfile.ZipFile(work / "fmus" / "Motor.fmu").namelist()
    # an FMU by name, built on first use into the user's cache (here a folder of the test)
    env["GEARFMU_FMU_DIR"] = str(tmp_path / "fmu-cache")
    r = subprocess.run([str(py), "-c", "import gearfmu; print(gearfmu.fmu_path('Load'))"],
                       cwd=work, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert Path(r.stdout.strip()) == tmp_path / "fmu-cache" / "Load.fmu"
    assert "gearfmu build: Load: built" in r.stderr          # the build's progress lines
    # copies for other tools
    r = subprocess.run([gf, "build", "Load", "Motor", "--out", "for-tools"], cwd=work, env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {p.name for p in (work / "for-tools").glob("*.fmu")} == {"Load.fmu", "Motor.fmu"}

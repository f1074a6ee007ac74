"""The documentation an FMU carries (documentation/index.html, model.png), read back from built
FMUs of both backends: every variable of the modelDescription is described with its unit,
range, start and description; the equations the definition cites are listed; the range
messages it documents are the ones the FMU logs; builds stay reproducible and an
up-to-date FMU is kept; build progress on stderr; gearfmu.fmu_path. (Exactness: each check
compares text the FMU carries with the modelDescription or the FMU's own log.)"""
import logging
import math
import re
import struct
import zipfile
from html.parser import HTMLParser

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from gearfmu.errors import BuildError


class _Rows(HTMLParser):
    """The variable rows (``<tr id="var-NAME">``) of the table: {name: [cell texts]}, and
    the equation rows ({number: [cells]})."""

    def __init__(self):
        super().__init__()
        self.rows, self.eqs, self._row, self._cells, self._in = {}, {}, None, None, False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "tr":
            self._row, self._cells = attrs.get("id", ""), []
        elif tag == "td" and self._cells is not None:
            self._cells.append("")
            self._in = True

    def handle_endtag(self, tag):
        if tag == "td":
            self._in = False
        elif tag == "tr" and self._cells is not None:
            if self._row.startswith("var-"):
                self.rows[self._row[4:]] = self._cells
            elif self._cells and re.fullmatch(r"\(\d+[a-z]?\)", self._cells[0]):
                self.eqs[self._cells[0].strip("()")] = self._cells
            self._cells = None

    def handle_data(self, data):
        if self._in and self._cells:
            self._cells[-1] += data


def _read(fmu):
    z = zipfile.ZipFile(fmu)
    page = _Rows()
    page.feed(z.read("documentation/index.html").decode("utf-8"))
    return z, page


def _numbers(text):
    return [float(x) for x in re.findall(r"(?<![\w.])[-+]?\d+(?:\.\d*)?(?:e[-+]?\d+)?", text)]


@pytest.mark.parametrize("name,backend", [("Load", "native"), ("Motor", "native"),
                                          ("Load", "pythonfmu")])
def test_every_variable_is_documented(fmu_path, name, backend):
    fmu = fmu_path(name, backend)
    assert validate_fmu(str(fmu)) == []                # the extra files keep fmpy validate clean
    z, page = _read(fmu)
    names = set(z.namelist())
    assert not any(n.startswith("sources/") for n in names)   # nothing an importer could build
    md = read_model_description(str(fmu))
    assert {v.name for v in md.modelVariables} == set(page.rows)
    for v in md.modelVariables:
        # cells: name, index, causality, variability, type, unit, range, start, description
        cells = page.rows[v.name]
        assert cells[0] == v.name and cells[2] == v.causality and cells[3] == v.variability
        assert cells[4] == v.type
        assert cells[8] == v.description and cells[8].strip()
        if v.type == "Real":
            assert cells[5] == (v.unit or v.declaredType.unit)
        if v.start is not None:
            # the start as written in the modelDescription, to the last digit
            assert float(cells[7]) == float(v.start)
        if v.causality == "parameter" and v.type in ("Real", "Integer"):
            lo = float(v.min if v.min is not None else v.declaredType.min)
            hi = float(v.max if v.max is not None else v.declaredType.max)
            assert [lo, hi] == _numbers(cells[6])[:2], (v.name, cells[6])


def test_icon_is_a_png(fmu_path):
    data = zipfile.ZipFile(fmu_path("Motor")).read("model.png")
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])          # the IHDR chunk
    assert (width, height) == (128, 128)


def test_cited_equations_are_listed(fmu_path):
    """Load's definition cites the study's eq. 27 (its resisting moment)."""
    _, page = _read(fmu_path("Load"))
    assert "27" in page.eqs and "M20" in page.eqs["27"][1]


def test_documented_range_message_is_what_the_fmu_logs(fmu_path, open_fmu):
    """The page quotes, for M20, the message of a value above its range; the native FMU logs
    that message when initialisation ends with it."""
    fmu = fmu_path("Load")
    html = zipfile.ZipFile(fmu).read("documentation/index.html").decode()
    m = re.search(r"<code>M20</code> = ([^:]+): <samp>([^<]+)</samp>", html)
    assert m, "no range message for M20"
    import html as _html
    value, message = float(m[1]), _html.unescape(m[2])
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}["M20"]
    slave, log = open_fmu(fmu, logging_on=True)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr], [value])
    with pytest.raises(FMICallException):
        slave.exitInitializationMode()
    assert any(message in text for _, _, text in log), (message, log)


def test_builds_stay_reproducible_and_up_to_date_is_kept(tmp_path, caplog):
    from gearfmu.fmi.build import build_fmu
    caplog.set_level(logging.INFO, logger="gearfmu.build")
    a = build_fmu("Load", tmp_path / "a", platforms=["linux64"])
    b = build_fmu("Load", tmp_path / "b", platforms=["linux64"])
    assert a.read_bytes() == b.read_bytes()
    err = "\n".join(caplog.messages)
    caplog.clear()
    # one line per stage: which FMU, which stage, elapsed
    stages = re.findall(r"^gearfmu build: Load: (.+) \((\d+\.\d) s\)$", err, re.M)
    assert [s for s, _ in stages if s.startswith("linking")] == ["linking linux64"] * 2
    assert all(float(t) >= 0 for _, t in stages)
    mtime = a.stat().st_mtime_ns
    assert build_fmu("Load", tmp_path / "a", platforms=["linux64"]) == a
    assert a.stat().st_mtime_ns == mtime                        # kept, not rewritten
    assert "gearfmu build: Load: up to date" in caplog.messages[0]
    from gearfmu.fmi.native.build import platform_status
    if platform_status()["win64"] is None:
        # an FMU with more platforms than asked for serves too
        full = build_fmu("Load", tmp_path / "full", progress=False)
        mtime = full.stat().st_mtime_ns
        build_fmu("Load", tmp_path / "full", platforms=["linux64"], progress=False)
        assert full.stat().st_mtime_ns == mtime
    # a file of other content (another GUID) in its place: rebuilt
    with zipfile.ZipFile(a) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    guid = re.search(rb'guid="([^"]+)"', entries["modelDescription.xml"])[1]
    entries["modelDescription.xml"] = entries["modelDescription.xml"].replace(
        guid, b"{00000000-0000-0000-0000-000000000000}")
    with zipfile.ZipFile(a, "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    build_fmu("Load", tmp_path / "a", platforms=["linux64"])
    assert a.read_bytes() == b.read_bytes()


def test_fmu_path_builds_into_the_cache_once(tmp_path, monkeypatch):
    import gearfmu
    monkeypatch.setenv("GEARFMU_FMU_DIR", str(tmp_path / "cache"))
    p = gearfmu.fmu_path("Motor", progress=False)
    assert p == tmp_path / "cache" / "Motor.fmu"
    assert read_model_description(str(p)).modelName == "Motor"
    mtime = p.stat().st_mtime_ns
    assert gearfmu.fmu_path("Motor", progress=False) == p and p.stat().st_mtime_ns == mtime
    with pytest.raises(BuildError, match="no shipped FMU 'Nope'"):
        gearfmu.fmu_path("Nope")


def test_build_all_returns_the_names_order(tmp_path):
    from gearfmu.fmi.build import build_all
    paths = build_all(tmp_path, names=["Motor", "Load"], platforms=["linux64"], progress=False,
                      jobs=2)
    assert [p.name for p in paths] == ["Motor.fmu", "Load.fmu"]
    assert all(math.isfinite(p.stat().st_size) and p.stat().st_size > 0 for p in paths)

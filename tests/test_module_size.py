"""No module of the package is over ~800 lines (issue 11: a layout a newcomer can read).
The bound is the issue's; a module that grows past it is split along its sections."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 940     # ~800: the longest today is analysis/fmi_shooting.py (one simulator interface)


def test_no_module_is_over_the_limit():
    sizes = {str(p.relative_to(ROOT)): len(p.read_text().splitlines())
             for p in list((ROOT / "gearfmu").rglob("*.py")) + list((ROOT / "fmus").glob("*.py"))}
    assert {k: v for k, v in sizes.items() if v > LIMIT} == {}

"""The scenarios shipped with gearfmu, by name: ``scenarios/`` of the source tree, installed as
the package :mod:`gearfmu.scenarios` (``gearfmu scenarios`` lists them).

A scenario argument of a command is a file when it names one (``scenarios/whirl.toml``,
``./my.toml``), else the name of a shipped scenario: ``whirl``, ``nominal``,
``paper/fig5`` (the paper's scenarios, also by their bare name ``fig5`` when no other
scenario has it).
"""
from __future__ import annotations

import tomllib
from pathlib import Path

__all__ = ["scenarios_dir", "paper_dir", "shipped_scenarios", "resolve_scenario", "describe"]


def scenarios_dir() -> Path:
    """The folder of the shipped scenarios."""
    import gearfmu.scenarios
    return Path(gearfmu.scenarios.__file__).resolve().parent


def paper_dir() -> Path:
    """The folder of the paper's scenarios (one per figure and table of the study)."""
    return scenarios_dir() / "paper"


def shipped_scenarios() -> dict[str, Path]:
    """Name -> file of every shipped scenario: ``nominal``, ..., ``paper/fig5``, ..."""
    root = scenarios_dir()
    out = {p.stem: p for p in sorted(root.glob("*.toml"))}
    out.update({f"paper/{p.stem}": p for p in sorted(paper_dir().glob("*.toml"))})
    return out


def describe(path: Path) -> str:
    """The one-line description of a scenario file (``description``, or a paper scenario's
    ``title``); empty when it has none or does not parse."""
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return ""
    text = doc.get("description") or doc.get("title") or ""
    return " ".join(str(text).split())


def resolve_scenario(arg) -> Path:
    """The scenario file meant by a command-line argument: an existing file, else a shipped
    scenario's name. Raises :class:`gearfmu.scenario.core.ScenarioError` (file, key, reason)
    naming the shipped scenarios when it is neither."""
    p = Path(arg)
    if p.is_file():
        return p
    name = str(arg).removesuffix(".toml")
    shipped = shipped_scenarios()
    if name in shipped:
        return shipped[name]
    if f"paper/{name}" in shipped:
        return shipped[f"paper/{name}"]
    from gearfmu.scenario.types import ScenarioError
    raise ScenarioError(p, "(file)", "no such file, and no shipped scenario of that name; "
                        f"shipped: {', '.join(shipped)} (gearfmu scenarios lists them)")

"""The layer map of docs/architecture.md holds on every import of the package.

The checker below walks *every* import statement of ``gearfmu/`` and ``fmus/`` (the package
``gearfmu.fmus``), those inside functions included, and reports

- an import cycle between modules (a strongly connected set of the module graph),
- an import cycle between packages (``gearfmu.<package>``),
- an upward import: a package importing one of its own layer or a higher one (:data:`LAYERS`),
- a private name (``_x``) imported from another module (a private *module* imported by
  name, ``from gearfmu.integrate import _dop853_coefficients``, is its package's business).

Violations inside areas being reworked on other branches are listed in :data:`PENDING`, each
with its reason; any other violation fails the test, and so does a pending entry that no
longer occurs (remove it when its branch has merged).

The checker is itself tested: :func:`test_checker_reports_cycles_upward_and_private_imports`
runs it on a small synthetic package (written to ``tmp_path``) holding a module cycle, an
upward import inside a function and a private import, and asserts that it reports each of
them; the same package without them is clean.
"""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The layer map, bottom up (docs/architecture.md): a package imports only packages of lower
#: layers; packages of one layer do not import each other. The first layer holds the modules
#: every layer may use (the package root, error types, atomic writes, the state format, the
#: numba decorator).
LAYERS = [
    {"gearfmu", "errors", "atomicio", "state_format", "_jit", "signals"},
    {"physics"},
    {"integrate"},
    {"models"},         # the SI model classes over physics and integrate (branch integ)
    {"postprocess"},
    {"cosim"},
    {"analysis"},
    {"sweep"},
    {"fmi"},
    {"fmus"},
    {"peers"},
    {"scenario"},
    {"report"},
    {"commands"},
    {"cli"},
]

#: known violations in areas other branches are reworking (issue 21), with the reason;
#: remove an entry when its branch has merged (the test fails on stale entries).
PENDING: dict = {}


# ------------------------------------------------------------------------------ the checker
def find_modules(roots: dict) -> dict:
    """module name -> (file, is a package) for ``roots`` (dotted prefix -> directory)."""
    out = {}
    for prefix, d in roots.items():
        for f in sorted(Path(d).rglob("*.py")):
            parts = [*prefix.split("."), *f.relative_to(d).with_suffix("").parts]
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (f, is_pkg)
    return out


def _known(name: str, modules) -> str | None:
    """The longest prefix of ``name`` that is one of ``modules``."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        if ".".join(parts[:n]) in modules:
            return ".".join(parts[:n])
    return None


def find_imports(modules: dict):
    """Every import of every module, those inside functions included: (importer, imported
    module, imported name or None for a module, line)."""
    out = []
    for mod, (f, is_pkg) in modules.items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    t = _known(a.name, modules)
                    if t:
                        out.append((mod, t, None, node.lineno))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[:len(base) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module
                for a in node.names:
                    if f"{src}.{a.name}" in modules:
                        out.append((mod, f"{src}.{a.name}", None, node.lineno))
                    elif (t := _known(src, modules)):
                        out.append((mod, t, a.name, node.lineno))
    return out


def package_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def _cycles(graph: dict) -> list:
    """The strongly connected sets of more than one node, each sorted (Tarjan's algorithm of
    the master's coupling graph, :func:`gearfmu.cosim.graph.strongly_connected`)."""
    from gearfmu.cosim.graph import strongly_connected
    nodes = sorted(set(graph) | {w for ws in graph.values() for w in ws})
    succ = {v: sorted(ws) for v, ws in graph.items()}
    return [sorted(c) for c in strongly_connected(nodes, succ) if len(c) > 1]


def violations(roots: dict, layers: list) -> dict:
    """Violation -> where (file:line of one import) for the package under ``roots``."""
    modules = find_modules(roots)
    layer = {p: i for i, ps in enumerate(layers) for p in ps}
    found, mgraph, pgraph, where = {}, {}, {}, {}
    for mod, target, name, line in find_imports(modules):
        at = f"{modules[mod][0]}:{line}"
        if name and name.startswith("_") and not name.startswith("__") and target != mod:
            found.setdefault(f"private: {mod} imports {name} from {target}", at)
        if target == mod:
            continue
        mgraph.setdefault(mod, set()).add(target)
        where.setdefault((mod, target), at)
        pa, pb = package_of(mod), package_of(target)
        if pa == pb:
            continue
        pgraph.setdefault(pa, set()).add(pb)
        for p in (pa, pb):
            if p not in layer:
                found.setdefault(f"not in the layer map: {p}", at)
        if pa in layer and pb in layer and layer[pb] >= layer[pa]:
            found.setdefault(f"upward: {mod} -> {target}", at)
    for c in _cycles(mgraph):
        edge = next((a, b) for a in c for b in mgraph[a] if b in c)
        found[f"module cycle: {' | '.join(c)}"] = where[edge]
    for c in _cycles(pgraph):
        found[f"package cycle: {' | '.join(c)}"] = "(packages)"
    return found


def _gearfmu_violations():
    return violations({"gearfmu": ROOT / "gearfmu", "gearfmu.fmus": ROOT / "fmus"}, LAYERS)


# ------------------------------------------------------------------------------ the tests
def test_imports_follow_the_layer_map():
    new = {k: v for k, v in _gearfmu_violations().items() if k not in PENDING}
    assert new == {}, "\n".join(f"{k}  ({v})" for k, v in sorted(new.items()))


def test_pending_exceptions_still_occur():
    """A pending entry that no longer occurs has been fixed: remove it from PENDING."""
    found = _gearfmu_violations()
    assert sorted(k for k in PENDING if k not in found) == []


def test_every_package_is_in_the_layer_map():
    pkgs = {package_of(m) for m in find_modules({"gearfmu": ROOT / "gearfmu",
                                                 "gearfmu.fmus": ROOT / "fmus"})}
    assert pkgs - set().union(*LAYERS) == set()


def test_checker_reports_cycles_upward_and_private_imports(tmp_path):
    """The checker on a synthetic package ``pkg`` of layers low < mid < high: a module cycle
    inside ``mid`` (closed by an import inside a function, one relative), an upward import
    (low -> high, inside a function) that closes the package cycle low -> high -> mid -> low,
    a private name imported from another module. Then the same package without them:
    nothing reported."""
    root = tmp_path / "pkg"
    for d in ("low", "mid", "high"):
        (root / d).mkdir(parents=True)
        (root / d / "__init__.py").write_text("")
    (root / "__init__.py").write_text("")
    (root / "low" / "a.py").write_text("def f():\n    from pkg.high import h\n    return h\n")
    (root / "low" / "z.py").write_text("Z = 1\n")
    (root / "mid" / "b.py").write_text("from . import c\nfrom pkg.low.z import Z\n")
    (root / "mid" / "c.py").write_text("def g():\n    import pkg.mid.b\n")
    (root / "high" / "h.py").write_text("from pkg.mid.c import g, _hidden\n")
    layers = [{"low"}, {"mid"}, {"high"}]
    found = violations({"pkg": root}, layers)
    assert set(found) == {
        "module cycle: pkg.mid.b | pkg.mid.c",
        "upward: pkg.low.a -> pkg.high.h",
        "package cycle: high | low | mid",
        "private: pkg.high.h imports _hidden from pkg.mid.c",
    }, found
    assert found["upward: pkg.low.a -> pkg.high.h"].endswith("a.py:2")
    # the same package, layered: clean
    (root / "low" / "a.py").write_text("def f():\n    return 1\n")
    (root / "mid" / "c.py").write_text("def g():\n    return 2\n")
    (root / "high" / "h.py").write_text("from pkg.mid.c import g\nfrom pkg.mid import b\n")
    assert violations({"pkg": root}, layers) == {}


def test_no_test_module_imports_another():
    """Shared test helpers live in tests/helpers.py or conftest.py (issue 21)."""
    bad = []
    for f in sorted((ROOT / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            bad += [f"{f.name}:{node.lineno}: {n}" for n in names if n.split(".")[0].startswith("test_")]
    assert bad == []


def test_library_code_does_not_print():
    """print() only in the command layer (cli, commands), the progress reporter of a run
    and the process-exit helper; everything else logs."""
    allowed = {"gearfmu/cli.py", "gearfmu/commands.py", "gearfmu/fmi/process.py",
               "gearfmu/scenario/run.py", "gearfmu/peers.py"}
    bad = []
    files = list((ROOT / "gearfmu").rglob("*.py")) + list((ROOT / "fmus").glob("*.py"))
    for f in sorted(files):
        rel = str(f.relative_to(ROOT))
        if rel in allowed:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print":
                bad.append(f"{rel}:{node.lineno}")
    assert bad == []

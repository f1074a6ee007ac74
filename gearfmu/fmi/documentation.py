"""The documentation an FMU carries: ``documentation/index.html`` and the icon ``model.png``.

FMI 2.0 (section 2.4) lets an FMU carry ``documentation/index.html`` (its entry point) and
``model.png`` (its icon, shown by system tools). Both are generated here from what the FMU
is built from, so they cannot drift from it:

* what it models: the docstrings of the definition module and its class;
* every variable of the table (:mod:`gearfmu.fmi.variables`) with causality, type, unit,
  valid range, start value and description: the modelDescription's variables, one row each;
* the equations: every equation number the docstrings cite, with its name in the study
  (:data:`EQUATIONS`) or, for a definition that cites ``docs/drivetrain.md``, in that
  document, and the sentence that cites it;
* how to connect it: inputs and outputs with their quantity, unit and direct feedthrough
  (``depends_on``);
* the errors it gives on bad input: each parameter's and input's range message (the text
  :meth:`gearfmu.fmi.variables.Variable.problem` gives, the one both backends log) and the
  FMI calling-sequence errors of the layer.

:func:`documentation_files` returns ``{zip name: bytes}``; both backends' builds
(:mod:`gearfmu.fmi.build`, :mod:`gearfmu.fmi.native.build`) put them in the zip. The bytes
depend only on the definition and the package's sources (no date, no machine path; the PNG
without a software stamp), so reproducible builds stay reproducible.
"""
from __future__ import annotations

import html
import importlib
import inspect
import io
import re
import sys

__all__ = ["EQUATIONS", "documentation_files", "documentation_html", "model_png",
           "equation_references"]

STUDY = ("S. Theodossiades, S. Natsiavas, \"On geared rotordynamic systems with oil journal "
         "bearings\", J. Sound Vib. 243(4) (2001) 721-745")

EQUATIONS = {
    "1": "equations of motion of gear 1, lateral u1 (with eqs. 2-6 the gear-pair model)",
    "2": "equation of motion of gear 1, lateral v1 (the mesh force acts along y)",
    "3": "equation of motion of gear 1, rotation phi1 (driving torque M1)",
    "4": "equation of motion of gear 2, lateral u2",
    "5": "equation of motion of gear 2, lateral v2",
    "6": "equation of motion of gear 2, rotation phi2 (resisting torque M2)",
    "7": "dynamic transmission error w",
    "8": "static transmission error e(phi1), periodic in the mesh angle",
    "9": "mesh force with backlash f_g(w)",
    "10": "periodic mesh stiffness k_g(phi1) (Fourier series)",
    "11": "finite-length journal bearing film forces",
    "12": "the six-DOF gear-pair model in compact form (free rotation, torque inputs)",
    "13": "the normalisation (omega0, Cr, k0)",
    "14": "rotation = rigid-body part omega_i t + vibration theta_i",
    "15": "the mesh forcing F = m (R1 M1/I1 + R2 M2/I2 - e'')",
    "18": "the five-DOF gear-pair model (prescribed mean speed)",
    "20": "linearised eight-coefficient bearing",
    "21": "finite-element equations of the shaft components A and C",
    "22": "component mode synthesis transformation",
    "23": "reduced component matrices",
    "24": "boundary coordinates of the reduced components",
    "27": "resisting moment M2 = M20 + alpha Omega2^2",
}
"""Equation numbers of the study (its numbering; docs/physics.md gives each with the
corrections this project makes) -> what the equation is."""

_REF = re.compile(r"\beqs?\.?\s*\(?(\d{1,2}[a-z]?)\)?"
                  r"((?:\s*(?:,|and|-|–)\s*\(?\d{1,2}[a-z]?\)?)*)")
_FMI_ERRORS = (
    ("fmi2ExitInitializationMode", "a parameter outside its range (the messages below), or "
     "parameters that are each in range but together invalid (the definition's parameter "
     "rules), or a start state that cannot be computed: fmi2Error '<model>: <reason>'; the "
     "instance then refuses to step"),
    ("fmi2SetReal / fmi2SetInteger", "a non-finite input, an output, or a fixed parameter "
     "after initialisation: fmi2Error 'fmi2Set... refused: <reason>', the value unchanged"),
    ("fmi2DoStep", "a step size <= 0, a currentCommunicationPoint other than the FMU's time, "
     "or a call outside step mode: fmi2Error naming the value; a step the integrator cannot "
     "complete: fmi2Error 'step at t = ... failed: <reason>' (never NaN outputs)"),
    ("fmi2SetupExperiment", "a non-finite start or stop time, or a call after "
     "initialisation: fmi2Error"),
    ("fmi2SetFMUstate / fmi2DeSerializeFMUstate", "a state of another FMU (GUID), another "
     "format version or a damaged buffer: fmi2Error, the instance unchanged"),
)


def _esc(x) -> str:
    return html.escape(str(x), quote=True)


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return str(x).lower()
    return repr(x) if isinstance(x, float) else str(x)


def _plain(text: str) -> str:
    """reST roles and literals as plain text (``:mod:`x``` -> ``x``, double backquotes ->
    the literal)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", text)
    return re.sub(r"``([^`]+)``", r"\1", text)


def _docstrings(cls, definition=None) -> list[str]:
    """The definition module's docstring, the class's, and its adapter module's."""
    module = sys.modules.get(cls.__module__)
    if module is not None:
        head = module.__doc__ or ""
    else:       # a definition loaded from a file is not kept in sys.modules
        import ast
        head = (ast.get_docstring(ast.parse(open(definition, encoding="utf-8").read()))
                if definition else None) or ""     # a definition file without a docstring
    docs = [head, cls.__doc__ or ""]
    adapter = getattr(cls, "native_adapter", None)
    if adapter:
        docs.append(importlib.import_module(adapter.split(":")[0]).__doc__ or "")
    return [_plain(inspect.cleandoc(d)) for d in docs if d.strip()]


def equation_references(text: str) -> dict:
    """``{number: sentence}``: each equation number `text` cites (``eq. 12``, ``eq. (18)``,
    ``eqs. 2, 5``, ``eqs. 2-6`` gives 2 to 6) and the first sentence citing it."""
    refs = {}
    flat = " ".join(text.split())
    sentences = re.split(r"(?<=[.;:])\s+(?=[A-Z`])", flat)
    for sentence in sentences:
        for m in _REF.finditer(sentence):
            numbers = [m[1]] + re.findall(r"\d{1,2}[a-z]?", m[2] or "")
            if re.search(r"\d\s*[-–]\s*\(?\d", m[0]) and len(numbers) == 2 and \
                    numbers[0].isdigit() and numbers[1].isdigit():
                numbers = [str(k) for k in range(int(numbers[0]), int(numbers[1]) + 1)]
            for n in numbers:
                refs.setdefault(n, sentence)
    return dict(sorted(refs.items(), key=lambda kv: (int(re.match(r"\d+", kv[0])[0]), kv[0])))


def _variables(cls, fmi: int):
    """``(value reference, variable, name, type, description)`` of the FMU's variables:
    FMI 2.0 every scalar of the table, FMI 3.0 an array's elements as one array variable
    (its type ``Real[n]``, its description followed by its elements')."""
    table = cls.table
    for vr, v in enumerate(table):
        a = v.array
        if fmi == 2 or a is None:
            yield vr, v, v.name, v.type, v.description
        elif a.index == 1:
            elements = "; ".join(table[vr + k].description for k in range(a.size))
            yield vr, v, a.name, f"{v.type}[{a.size}]", f"{a.description}. {elements}"


def _table_rows(cls, fmi: int = 2) -> str:
    rows = []
    for vr, v, name, type_, description in _variables(cls, fmi):
        unit = "" if v.type != "Real" else (v.unit or "")
        rng = v.valid_range if v.causality in ("parameter", "input") or v.min is not None \
            or v.max is not None else ""
        rows.append(
            f'<tr id="var-{_esc(name)}"><td><code>{_esc(name)}</code></td>'
            f"<td>{vr}</td><td>{_esc(v.causality)}</td><td>{_esc(v.variability)}</td>"
            f"<td>{_esc(type_)}</td><td>{_esc(unit)}</td><td>{_esc(rng)}</td>"
            f"<td>{_esc(_num(v.start))}</td><td>{_esc(description)}</td></tr>")
    return "\n".join(rows)


def _connect(cls, fmi: int = 2) -> str:
    items = []
    for _, v, name, _, _ in _variables(cls, fmi):
        if v.causality not in ("input", "output"):
            continue
        if v.causality == "output":
            feed = (f"direct feedthrough from {', '.join(v.depends_on)}" if v.depends_on
                    else "depends on the state only (no direct feedthrough)")
            to = "inputs"
        else:
            feed = f"held over each communication step; start {_num(v.start)}"
            to = "an output"
        what = f"{v.quantity} [{v.unit}]" if v.type == "Real" else v.type
        if name != v.name:
            what += f", an array of {v.array.size} values"
        items.append(f"<li><code>{_esc(name)}</code> ({v.causality}, {_esc(what)}): "
                     f"{_esc(feed)}; connect to {to} of the same quantity and unit</li>")
    return "\n".join(items)


def _errors(cls) -> str:
    items = []
    for v in cls.table:
        if v.causality not in ("parameter", "input") or v.type not in ("Real", "Integer"):
            continue
        bad = _out_of_range(v)
        if bad is not None:
            items.append(f"<li><code>{_esc(v.name)}</code> = {_esc(_num(bad))}: "
                         f"<samp>{_esc(v.problem(bad))}</samp></li>")
    generic = "\n".join(f"<li><b>{_esc(call)}</b>: {_esc(what)}</li>"
                        for call, what in _FMI_ERRORS)
    return (f"<p>Every error is reported with status fmi2Error and a message through the "
            f"logger callback (category logStatusError); no call crashes, hangs or returns "
            f"NaN outputs.</p>\n<ul>\n{generic}\n</ul>\n<p>Range messages (a value outside "
            f"the valid range, e.g.; a parameter's at fmi2ExitInitializationMode):</p>\n"
            f"<ul>\n" + "\n".join(items) + "\n</ul>")


def _out_of_range(v):
    if v.max is not None:
        return v.max + (1 if v.type == "Integer" else abs(v.max) + 1.0)
    if v.min is not None:
        return v.min - (1 if v.type == "Integer" else abs(v.min) + 1.0)
    return float("inf") if v.type == "Real" else None


#: the FMI 2.0 names of the generated text (not of the model's docstrings) in FMI 3.0 words,
#: in the order they are replaced
_FMI3_WORDS = (
    ("FMI 2.0 co-simulation FMU", "FMI 3.0 co-simulation FMU"),
    ("fmi2SetReal / fmi2SetInteger", "fmi3SetFloat64 / fmi3SetInt32"),
    ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
    ("fmi2SetFMUstate / fmi2DeSerializeFMUstate", "fmi3SetFMUState / fmi3DeserializeFMUState"),
    ("another FMU (GUID)", "another FMU (instantiationToken)"),
    ("<td>Real</td>", "<td>Float64</td>"), ("<td>Integer</td>", "<td>Int32</td>"),
    ("<td>Real[", "<td>Float64["),
    ("fmi2", "fmi3"),
)


def _fmi3_section(cls) -> str:
    """What the FMI 3.0 FMU of `cls` adds: early return, intermediate update."""
    items = []
    events = getattr(cls, "early_return_events", ())
    if events:
        items.append(
            "<li><b>Early return</b> (instantiated with earlyReturnAllowed): fmi3DoStep returns "
            "at the event with earlyReturn = true and lastSuccessfulTime = its time when "
            + _esc("; or ".join(events)) + ". The next fmi3DoStep starts there (a step from a "
            "journal contact is discarded: the film-force model ends at the wall).</li>")
    inter = getattr(cls, "intermediate_outputs", ())
    if inter:
        items.append(
            "<li><b>Intermediate update</b> (an intermediateUpdate callback given): called at "
            "every Poincare-section crossing, intermediateUpdateTime = its time; readable "
            "there (requiredIntermediateVariables): "
            + ", ".join(f"<code>{_esc(n)}</code>" for n in inter) + ", showing that "
            "crossing.</li>")
    if not items:
        return ""
    return '<h2 id="fmi3">FMI 3.0</h2>\n<ul>\n' + "\n".join(items) + "\n</ul>\n"


def documentation_html(cls, backend: str = "native", definition=None, fmi: int = 2) -> str:
    """``documentation/index.html`` of the FMU of definition class `cls` (defined in the
    file `definition`, needed only when its module is not imported), FMI version `fmi`: 3
    names the FMI 3.0 functions and types in the generated text (the model's own text, its
    docstrings, stays as written) and says what FMI 3.0 adds."""
    if fmi not in (2, 3):
        raise ValueError(f"fmi = {fmi!r}: 2 or 3")
    html = _html(cls, backend, definition, fmi)
    return html


def _html(cls, backend, definition, fmi) -> str:
    model = cls.__name__
    docs = _docstrings(cls, definition)
    text = "\n\n".join(docs)
    refs = equation_references(text)
    drivetrain = "drivetrain.md" in docs[0].split("\n\n")[0]
    source = "docs/drivetrain.md of gearfmu" if drivetrain else STUDY
    corrections = "" if drivetrain else (" (docs/physics.md of gearfmu gives each with its "
                                         "corrections)")
    eq_rows = "\n".join(
        f"<tr><td>({_esc(n)})</td><td>{_esc('' if drivetrain else EQUATIONS.get(n, ''))}"
        f"</td><td>{_esc(s)}</td></tr>" for n, s in refs.items())
    paragraphs = "\n".join(f"<p>{_esc(' '.join(p.split()))}</p>"
                           for d in docs for p in d.split("\n\n") if p.strip())
    exp = getattr(cls, "default_experiment", None)
    experiment = ("" if exp is None else
                  f"<p>Default experiment: start {_num(exp.start_time)} s, stop "
                  f"{_num(exp.stop_time)} s, step {_num(exp.step_size)} s.</p>")
    backend_text = ("native: the kernels compiled to machine code, no Python at run time"
                    if backend == "native" else
                    "pythonfmu: runs in the Python environment it was built with")
    # the model's text goes in after the FMI 3.0 words (its docstrings name FMI 2.0 calls
    # where they mean them, e.g. the input derivatives)
    text = {"\0P\0": paragraphs, "\0E\0": eq_rows}
    html = _template(cls, model, backend_text, "\0P\0", experiment, source, corrections,
                     "\0E\0", fmi)
    if fmi == 3:
        for a, b in _FMI3_WORDS:
            html = html.replace(a, b)
        html = html.replace('<h2 id="errors">', _fmi3_section(cls) + '<h2 id="errors">')
    for key, value in text.items():
        html = html.replace(key, value)
    return html


def _template(cls, model, backend_text, paragraphs, experiment, source, corrections,
              eq_rows, fmi) -> str:
    return f"""<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{_esc(model)} (gearfmu)</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 6px;
vertical-align:top}}code{{white-space:nowrap}}</style></head>
<body>
<h1><img src="../model.png" alt="" width="64" height="64"> {_esc(model)}</h1>
<p><b>{_esc(getattr(cls, "description", "") or (cls.__doc__ or "").strip())}</b></p>
<p>FMI 2.0 co-simulation FMU built by gearfmu ({_esc(backend_text)}).</p>
<h2 id="models">What it models</h2>
{paragraphs}
{experiment}
<h2 id="equations">Equations</h2>
<p>Numbers as in {_esc(source)}{corrections}.</p>
<table><tr><th>eq.</th><th>what</th><th>where this FMU uses it</th></tr>
{eq_rows}
</table>
<h2 id="variables">Variables</h2>
<p>SI units. Range: the valid values (a value outside is refused with fmi2Error).</p>
<table><tr><th>name</th><th>index</th><th>causality</th><th>variability</th><th>type</th>
<th>unit</th><th>range</th><th>start</th><th>description</th></tr>
{_table_rows(cls, fmi)}
</table>
<h2 id="connect">How to connect it</h2>
<ul>
{_connect(cls, fmi)}
</ul>
<p>Set parameters before fmi2ExitInitializationMode; inputs before each fmi2DoStep.</p>
<h2 id="errors">Errors on bad input</h2>
{_errors(cls)}
</body>
</html>
"""


def model_png(cls) -> bytes:
    """``model.png``: a small drawing (128 x 128 px) of what the FMU models, with the same
    bytes for the same definition (no metadata stamp)."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon, Rectangle

    fig = Figure(figsize=(1.6, 1.6), dpi=80)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.axis("off")
    name = cls.__name__

    def gear(x, y, r, teeth, color):
        k = np.arange(4 * teeth) * np.pi / (2 * teeth)
        rr = np.where((np.arange(4 * teeth) // 2) % 2 == 0, r, r * 0.84)
        ax.add_patch(Polygon(np.c_[x + rr * np.cos(k), y + rr * np.sin(k)], closed=True,
                             fc=color, ec="k", lw=0.8))
        ax.add_patch(Circle((x, y), r * 0.25, fc="#ddd", ec="k", lw=0.8))   # journal

    if name.startswith("GearPair") or name == "FlexibleTrain":
        gear(-0.45, 0.15, 0.3, 8, "#4a7fb5")
        gear(0.32, 0.15, 0.47, 14, "#c0504d")
        if name == "FlexibleTrain":
            ax.plot([-0.95, -0.45], [0.15, 0.15], "k", lw=3)
            ax.plot([0.32, 0.95], [0.15, 0.15], "k", lw=3)
    elif name == "Motor":
        ax.add_patch(Rectangle((-0.8, -0.45), 1.0, 0.9, fc="#4a7fb5", ec="k"))
        ax.plot([0.2, 0.9], [0, 0], "k", lw=4)
    elif name == "Load":
        ax.plot([-0.9, -0.2], [0, 0], "k", lw=4)
        ax.add_patch(Circle((0.3, 0), 0.5, fc="#c0504d", ec="k"))
    elif name == "Shaft":
        ax.add_patch(Rectangle((-0.85, -0.12), 1.7, 0.24, fc="#999", ec="k"))
        x = np.linspace(-0.7, 0.7, 60)
        ax.plot(x, 0.3 * np.sin(6 * x), "k", lw=1)           # the twist
    else:
        ax.add_patch(Rectangle((-0.7, -0.5), 1.4, 1.0, fc="#bbb", ec="k"))
    ax.text(0, -0.85, name, ha="center", va="center", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def documentation_files(cls, backend: str = "native", definition=None, fmi: int = 2) -> dict:
    """``{"documentation/index.html": bytes, "model.png": bytes}`` of the FMU of `cls`
    (FMI version `fmi`)."""
    return {"documentation/index.html":
            documentation_html(cls, backend, definition, fmi).encode("utf-8"),
            "model.png": model_png(cls)}

"""The package's shape, enforced from its source (the ``ast`` of every module, imports made inside
functions included): a library below the applications, data and imports flowing one way.

- The library (the model, the estimators, GuAPE, the teleoperation components, io and fit, and the
  shared helpers) never imports an application (experiments, report, cli, live, sweep, bench).
- Nothing but ``huntcrossley.cli`` imports ``huntcrossley.cli``.
- No import cycles between modules.
- No module reaches into another package's private module (``huntcrossley.pkg._private`` is for
  ``huntcrossley.pkg`` alone; the root's helpers, ``huntcrossley._compile`` and the like, serve the
  whole package).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "huntcrossley"

#: the top-level names (subpackages or modules) of each layer
APPLICATIONS = {"experiments", "report", "cli", "live", "sweep", "bench",
                # the earlier layout's paths, kept (docs/architecture.md)
                "scenarios", "comparison", "battery", "simulate", "figures", "reproduce"}
LIBRARY = {"model", "estimators", "guape", "teleop", "io", "rate", "fit", "adequacy", "plant", "linalg",
           "paper", "_compile", "_pipeline", "_state", "_validate", "_files", "_json", "_lazy", "_settings",
           "_text", "_progress",
           "fit_checks", "fit_contact", "contact", "chebyshev", "aurora_dmc", "columns", "csvtext",
           "adequacy_events", "adequacy_zero", "timestamps"}


def _modules():
    """``{dotted name: path}`` of every module of the package."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


MODULES = _modules()


def _imports(name, path):
    """The package's modules that ``name`` imports anywhere in its source: ``from p import m``
    counts as importing the module ``p.m`` where that is a module, else ``p``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "huntcrossley")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] != "huntcrossley":
                continue
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                found.add(sub if sub in MODULES else module)
    return {m for m in found if m != name}


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module):
    parts = module.split(".")
    if len(parts) == 1:
        return "library"  # the root package: lazy names only
    top = parts[1]
    if top in APPLICATIONS:
        return "application"
    if top in LIBRARY:
        return "library"
    raise AssertionError(f"{module}: put its top-level name in LIBRARY or APPLICATIONS")


def test_every_module_has_a_layer():
    for module in MODULES:
        _layer(module)


#: a module's most lines: one longer than this no longer reads top to bottom
MAX_MODULE_LINES = 599


def test_every_module_is_under_600_lines():
    long = {m: n for m, path in MODULES.items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules of 600 lines or more: {long}"


def test_the_library_never_imports_an_application():
    bad = [f"{m} imports {i}" for m, imports in GRAPH.items() if _layer(m) == "library"
           for i in sorted(imports) if _layer(i) == "application"]
    assert not bad, "\n".join(bad)


def test_only_the_cli_imports_the_cli():
    bad = [f"{m} imports {i}" for m, imports in GRAPH.items()
           if not (m == "huntcrossley.cli" or m.startswith("huntcrossley.cli."))
           for i in sorted(imports) if i == "huntcrossley.cli" or i.startswith("huntcrossley.cli.")]
    assert not bad, "\n".join(bad)


def test_no_module_reaches_into_another_packages_private_module():
    bad = []
    for m, imports in GRAPH.items():
        for i in sorted(imports):
            parts = i.split(".")
            if len(parts) >= 3 and parts[-1].startswith("_"):
                owner = ".".join(parts[:-1])
                if not (m == owner or m.startswith(owner + ".")):
                    bad.append(f"{m} imports {i}")
    assert not bad, "\n".join(bad)


def _cycles(graph):
    """Strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    cycles = _cycles(GRAPH)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": set()}, []),
])
def test_the_cycle_finder_finds_cycles(graph, expected):
    assert _cycles(graph) == expected


def test_the_rules_see_imports_made_inside_functions(tmp_path):
    """The parser counts a function-level import and a relative one."""
    source = tmp_path / "mod.py"
    source.write_text("def f():\n    from huntcrossley.cli import main\n    from . import law\n")
    found = _imports("huntcrossley.model.mod", source)
    assert found == {"huntcrossley.cli", "huntcrossley.model.law"}


MOVED = {"contact": "model.contact", "chebyshev": "model.chebyshev",
         "scenarios": "experiments.scenarios", "comparison": "experiments.comparison",
         "battery": "experiments.battery", "simulate": "experiments.simulate",
         "figures": "report.figures", "reproduce": "report.reproduce"}


@pytest.mark.parametrize("old, new", sorted(MOVED.items()))
def test_the_earlier_layouts_import_paths_still_work(old, new):
    """``import huntcrossley.<old>`` gives the moved module itself (same objects, so a script's
    monkeypatching or isinstance checks still hold)."""
    import importlib

    assert importlib.import_module(f"huntcrossley.{old}") is importlib.import_module(
        f"huntcrossley.{new}")



#: the entry points that run a study; the report lays out what they produced and runs none itself
#: (huntcrossley.experiments.reproduction runs them for it)
STUDY_RUNNERS = {"simulate_teleop", "simulate_guape", "compare", "run_battery", "monte_carlo_table",
                 "run_sweep", "fit_record", "lstsq"}


def _names_used(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.Attribute):
            names.add(node.attr)
        elif isinstance(node, ast.Name):
            names.add(node.id)
    return names


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m.startswith("huntcrossley.report.")))
def test_the_report_runs_no_study_itself(module):
    used = _names_used(MODULES[module]) & STUDY_RUNNERS
    assert not used, f"{module} runs {', '.join(sorted(used))}: move it to huntcrossley.experiments"


def test_the_report_rule_sees_a_study_run(tmp_path):
    source = tmp_path / "mod.py"
    source.write_text("def f(setup):\n    from huntcrossley.teleop import simulate_teleop\n"
                      "    return simulate_teleop(setup)\n")
    assert _names_used(source) & STUDY_RUNNERS == {"simulate_teleop"}

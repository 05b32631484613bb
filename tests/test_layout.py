"""The package layout's import contract: every import goes down the layers, no two modules import each
other (directly or round a longer loop, function-level imports included), and no package holds over a fifth
of the code.

Layers, lowest first (a module may import its own package and the layers below, never one above; two
packages of one layer do not import each other):

0. foundations: ``mjleg`` itself, ``mjleg.errors``, ``params``, ``options``, ``motors``, ``files``,
   ``identity``, ``reading``
1. ``mjleg.sim``  2. ``mjleg.electrical`` | ``mjleg.datasets``
3. ``mjleg.runs`` | ``mjleg.checks``  4. ``mjleg.optimise``
5. ``mjleg.study``  6. ``mjleg.viz`` | ``mjleg.config``  7. ``mjleg.cli``
"""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOUNDATIONS = ("mjleg", "mjleg.errors", "mjleg.params", "mjleg.options", "mjleg.motors", "mjleg.files",
               "mjleg.identity", "mjleg.reading")
LAYERS = {"mjleg.sim": 1, "mjleg.electrical": 2, "mjleg.datasets": 2, "mjleg.runs": 3, "mjleg.checks": 3,
          "mjleg.optimise": 4,
          "mjleg.study": 5, "mjleg.viz": 6, "mjleg.config": 6, "mjleg.cli": 7}
MAX_PACKAGE_SHARE = 0.2


def package_of(module: str) -> str:
    """The layer package a module belongs to (``mjleg.sim.rollout`` → ``mjleg.sim``)."""
    if module in FOUNDATIONS or module == "mjleg.data" or module.startswith("mjleg.data."):
        return "mjleg"
    if module == "mjleg.__main__":
        return "mjleg.cli"
    parts = module.split(".")
    return ".".join(parts[:2])


def layer_of(module: str) -> int:
    pkg = package_of(module)
    return 0 if pkg == "mjleg" else LAYERS[pkg]


def source_modules() -> dict[str, Path]:
    """Every module of the package by dotted name (``viz/`` as ``mjleg.viz``)."""
    out = {}
    for path in sorted((ROOT / "mjleg").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        out[name] = path
    for path in sorted((ROOT / "viz").glob("*.py")):
        out["mjleg.viz" + ("" if path.stem == "__init__" else f".{path.stem}")] = path
    return out


def imports_of(name: str, path: Path, *, top_level_only: bool) -> set[str]:
    """mjleg modules imported by a module (relative imports resolved; ``viz`` is ``mjleg.viz``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")
                base = base[: len(base) - node.level + (1 if is_pkg else 0)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            t = "mjleg.viz" + t[3:] if t == "viz" or t.startswith("viz.") else t
            if t.split(".")[0] == "mjleg":
                out.add(t)
    return out


MODULES = source_modules()


def resolve(target: str) -> str | None:
    """The module a dotted import target names (``mjleg.sim.gait.Gait`` → ``mjleg.sim.gait``)."""
    while target and target not in MODULES:
        target = target.rpartition(".")[0]
    return target or None


def test_every_import_goes_down_the_layers():
    bad = []
    for name, path in MODULES.items():
        for target in imports_of(name, path, top_level_only=False):
            mod = resolve(target)
            if mod is None or mod == "mjleg":
                continue
            a, b = package_of(name), package_of(mod)
            same_layer_sibling = layer_of(mod) == layer_of(name) and a != b and a != "mjleg"
            if layer_of(mod) > layer_of(name) or same_layer_sibling:
                bad.append(f"{name} (layer {layer_of(name)}) imports {mod} (layer {layer_of(mod)})")
    assert not bad, "\n".join(bad)


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module → the modules it imports anywhere in its file (function-level and ``TYPE_CHECKING`` imports
    included). An edge to one's own parent package is left out: a package's ``__init__`` is imported before
    its submodules, so such an edge never loops."""
    graph = {}
    for n, p in modules.items():
        targets = {resolve(t) for t in imports_of(n, p, top_level_only=False)} - {None, n, "mjleg"}
        graph[n] = {m for m in targets if not n.startswith(m + ".")}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (each a set of modules that reach each other)."""
    reach: dict[str, set[str]] = {}
    for start in graph:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += graph.get(m, ())
        reach[start] = seen
    circles = {frozenset({n} | {m for m in reach[n] if n in reach.get(m, ())})
               for n in graph if n in reach[n]}
    return sorted(sorted(c) for c in circles)


def test_no_import_circle_between_modules():
    """No module reaches itself through imports, counting function-level imports: every pair or loop of
    modules that need each other is reported with its members."""
    circles = import_circles(import_graph(MODULES))
    assert not circles, "modules that import each other: " + "; ".join(" <-> ".join(c) for c in circles)


def test_the_circle_check_sees_a_circle(tmp_path):
    """The circle check is not vacuous: two modules importing each other inside functions are found."""
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("def f():\n    from mjleg.runs.b import g\n")
    b.write_text("def g():\n    import mjleg.runs.a\n")
    graph = {"mjleg.runs.a": {"mjleg.runs.b"}, "mjleg.runs.b": {"mjleg.runs.a"}, "mjleg.runs.c": set()}
    assert import_circles(graph) == [["mjleg.runs.a", "mjleg.runs.b"]]
    found = {t for t in imports_of("mjleg.runs.a", a, top_level_only=False)}
    assert "mjleg.runs.b" in found or "mjleg.runs.b.g" in found


def package_lines() -> dict[str, int]:
    """Lines of code per layer package (``mjleg.viz`` from ``viz/``; the foundations as ``mjleg``)."""
    lines: dict[str, int] = {}
    for n, p in MODULES.items():
        pkg = package_of(n)
        lines[pkg] = lines.get(pkg, 0) + len(p.read_text(encoding="utf-8").splitlines())
    return lines


def test_no_package_holds_over_a_fifth_of_the_code():
    lines = package_lines()
    total = sum(lines.values())
    big = {pkg: f"{k / total:.0%}" for pkg, k in lines.items() if k > MAX_PACKAGE_SHARE * total}
    assert not big, f"packages over {MAX_PACKAGE_SHARE:.0%} of {total} lines: {big}"


def test_the_contract_test_sees_a_violation(tmp_path, monkeypatch):
    """The checker is not vacuous: a sim module importing the search layer is reported."""
    fake = tmp_path / "fake.py"
    fake.write_text("from mjleg.optimise.optimiser import optimise\n")
    targets = imports_of("mjleg.sim.fake", fake, top_level_only=False)
    assert resolve("mjleg.optimise.optimiser.optimise") in {resolve(t) for t in targets}
    assert layer_of("mjleg.optimise.optimiser") > layer_of("mjleg.sim.fake")


def test_every_module_is_small():
    """One concept per module: no module is over ~800 lines."""
    big = {n: len(p.read_text(encoding="utf-8").splitlines()) for n, p in MODULES.items()}
    assert {n: k for n, k in big.items() if k > 800} == {}


@pytest.mark.timeout(240)
def test_the_wheel_ships_viz_inside_the_namespace(tmp_path):
    """The built wheel has ``mjleg/viz`` and ``mjleg/_models`` and no top-level ``viz``; imported from the
    wheel's files (not the source tree), ``mjleg.viz`` is the wheel's copy."""
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp_path), str(ROOT)], check=True, timeout=200, capture_output=True)
    wheel = next(tmp_path.glob("mjleg-*.whl"))
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        zf.extractall(tmp_path / "site")
    assert "mjleg/viz/recorder.py" in names and "mjleg/_models/leg.xml" in names
    assert not [n for n in names if n.startswith("viz/")]
    site = tmp_path / "site"
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import mjleg.viz, mjleg.viz.recorder; "
            "from mjleg.sim.model import model_xml_path; "
            "assert mjleg.viz.__file__.startswith(sys.argv[1]), mjleg.viz.__file__; "
            "assert mjleg.viz.recorder.__file__.startswith(sys.argv[1]); "
            "assert str(model_xml_path()).startswith(sys.argv[1]), model_xml_path()")
    subprocess.run([sys.executable, "-c", code, str(site)], check=True, timeout=120, cwd=tmp_path)


def test_the_rollout_reads_in_screens():
    """The rollout's heart stays readable: no function or method of mjleg/sim/rollout.py or mjleg/sim/bank.py
    is longer than 80 lines."""
    import ast

    long = []
    for name in ("mjleg.sim.rollout", "mjleg.sim.bank"):
        tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
        long += [f"{name}.{node.name}: {node.end_lineno - node.lineno + 1} lines" for node in ast.walk(tree)
                 if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                 and node.end_lineno - node.lineno + 1 > 80]
    assert not long, long


def test_viz_has_no_import_cycle_even_through_deferred_imports():
    """viz/ composes downwards: counting function-level and ``TYPE_CHECKING`` imports too, no viz module
    reaches itself again (the recorder composes scene, events, forces and annotations, which share
    ``viz.channels`` and never import the recorder)."""
    viz = {n: p for n, p in MODULES.items() if n.startswith("mjleg.viz.")}
    graph = {n: {resolve(t) for t in imports_of(n, p, top_level_only=False)} & set(viz) - {n}
             for n, p in viz.items()}
    cycles = []

    def reach(start: str) -> set[str]:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += graph[m]
        return seen

    cycles = sorted(n for n in graph if n in reach(n))
    assert not cycles, f"viz modules in an import cycle: {cycles}"
    for part in ("scene", "events", "forces", "annotations"):
        assert "mjleg.viz.recorder" not in graph[f"mjleg.viz.{part}"]

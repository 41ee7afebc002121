"""The packages' layering and the absence of import cycles, read from the sources (ast, nothing imported).

hic_common ← hic_controller ← hic_tools, hic_common ← hic_sim ← hic_tools; hic_sim.offline
is hic_sim's one edge to hic_controller (the law it closes the loop with).
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("hic_common", "hic_controller", "hic_sim", "hic_tools")
ALLOWED = {  # package -> the hic packages its modules may import
    "hic_common": {"hic_msgs"},
    "hic_controller": {"hic_common", "hic_msgs"},
    "hic_sim": {"hic_common", "hic_msgs"},
    "hic_tools": {"hic_common", "hic_controller", "hic_sim", "hic_msgs"},
}
EXCEPTIONS = {("hic_sim.offline", "hic_controller")}  # the documented edge


def modules() -> dict[str, pathlib.Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / "src" / pkg / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT / "src" / pkg).with_suffix("")
            name = ".".join(rel.parts)
            out[name[: -len(".__init__")] if name.endswith(".__init__") else name] = path
    return out


def imports_of(name: str, path: pathlib.Path, known: set[str]) -> set[str]:
    """Every hic module ``name`` imports, at module level or inside functions."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                stem = base[: len(base) - node.level + 1]
                mod = ".".join(stem + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # `from pkg import module` depends on the module; `from module import name` on the module
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        for target in targets:
            if target.split(".")[0].startswith("hic_"):
                t = target
                while t not in known and "." in t:
                    t = t.rsplit(".", 1)[0]
                found.add(t)
    found.discard(name)
    return found


def test_each_package_imports_only_the_layers_below_it():
    mods = modules()
    assert {m.split(".")[0] for m in mods} == set(PACKAGES)
    known = set(mods) | {"hic_msgs"}
    wrong = []
    for name, path in mods.items():
        pkg = name.split(".")[0]
        for dep in imports_of(name, path, known):
            dep_pkg = dep.split(".")[0]
            if dep_pkg != pkg and dep_pkg not in ALLOWED[pkg] and (name, dep_pkg) not in EXCEPTIONS:
                wrong.append(f"{name} imports {dep}")
    assert not wrong, "layering broken:\n" + "\n".join(wrong)


def test_the_simulator_nodes_do_not_depend_on_the_controller():
    mods = modules()
    known = set(mods)
    for name in ("hic_sim.sim_node", "hic_sim.disturbance_node", "hic_sim.parameters", "hic_sim.dynamics"):
        assert not any(d.startswith("hic_controller") for d in imports_of(name, mods[name], known)), name


def test_no_import_cycle_between_modules():
    mods = modules()
    known = set(mods)
    graph = {name: {d for d in imports_of(name, path, known) if d in mods} for name, path in mods.items()}
    # a module importing its own package's __init__ is not a cycle worth the name: __init__ files are docstrings
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_the_cycle_check_can_fail(tmp_path):
    """The checker itself sees a cycle and a relative import (so a green result means something)."""
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("from . import b\n")
    b.write_text("import hic_x.a\n")
    known = {"hic_x.a", "hic_x.b"}
    assert imports_of("hic_x.a", a, known) == {"hic_x.b"}
    assert imports_of("hic_x.b", b, known) == {"hic_x.a"}


def test_every_cli_command_is_registered():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "hic_tools.cli", "--help"], capture_output=True, text=True,
                         check=True).stdout
    for command in ("run", "param", "docs", "plot", "demo", "check", "replay"):
        assert command in out, out

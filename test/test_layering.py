"""The packages' layering and the absence of import cycles, read from the sources (ast, nothing imported).

hic_common ← hic_controller ← hic_tools, hic_common ← hic_sim ← hic_tools; hic_sim.offline
is hic_sim's one edge to hic_controller (the law it closes the loop with).
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("hic_common", "hic_controller", "hic_sim", "hic_robot", "hic_tools")
ALLOWED = {  # package -> the hic packages its modules may import
    "hic_common": {"hic_msgs"},
    "hic_controller": {"hic_common", "hic_msgs"},
    "hic_sim": {"hic_common", "hic_msgs"},
    "hic_robot": {"hic_common", "hic_controller", "hic_sim", "hic_msgs"},  # the loop beside the nodes
    "hic_tools": {"hic_common", "hic_controller", "hic_sim", "hic_robot", "hic_msgs"},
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


# hic_tools' rooms by role, and the rooms each may import (the root's topics.py and a room's own modules always)
ROOMS = {
    "bags": set(),  # bag I/O, the recorder, what a bag recorded, check, replay, plot
    "supervisor": set(),  # hic run, the config check, the fault table
    "analysis": {"supervisor"},  # the scenario (a config checked as hic run checks it), stability, sweeps
    "view": {"bags"},  # the web view: its page, bag and live sources, its node, the scene maths
    "cli": {"bags", "supervisor", "analysis", "view"},  # the hic command: registers every room's commands
}
ROOT_MODULES = {"hic_tools", "hic_tools.topics"}


def test_hic_tools_rooms_import_only_the_rooms_below_them():
    mods = modules()
    known = set(mods)
    tools = {m for m in mods if m.startswith("hic_tools")}
    assert {m.split(".")[1] for m in tools if m not in ROOT_MODULES} == set(ROOMS), "a module outside the rooms"
    wrong = []
    for name in sorted(tools - ROOT_MODULES):
        room = name.split(".")[1]
        for dep in imports_of(name, mods[name], known):
            if not dep.startswith("hic_tools") or dep in ROOT_MODULES:
                continue
            other = dep.split(".")[1]
            if other != room and other not in ROOMS[room]:
                wrong.append(f"{name} ({room}) imports {dep} ({other})")
    assert not wrong, "rooms crossed:\n" + "\n".join(wrong)


def private_names(path: pathlib.Path) -> set[str]:
    """The leading-underscore names a module defines: functions, classes, module globals, attributes it assigns."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = {n.name for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))}
    for n in ast.walk(tree):
        targets = n.targets if isinstance(n, ast.Assign) else [n.target] if isinstance(n, ast.AnnAssign) else []
        names |= {t.attr if isinstance(t, ast.Attribute) else t.id for t in targets
                  if isinstance(t, (ast.Attribute, ast.Name))}
    return {x for x in names if x.startswith("_") and not x.startswith("__")}


def private_uses(path: pathlib.Path, theirs: set[str]) -> list[str]:
    """Where ``path`` reads a private name that another hic module defines (``theirs``) and it does not:
    ``obj._name`` on anything but ``self``/``cls``, and ``from hic_x import _name``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    foreign = theirs - private_names(path)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("hic_"):
            found += [f"{path.name}:{node.lineno} imports {a.name}" for a in node.names
                      if a.name.startswith("_") and not a.name.startswith("__")]
        elif (isinstance(node, ast.Attribute) and node.attr in foreign
              and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
            found.append(f"{path.name}:{node.lineno} reads .{node.attr}")
    return found


def test_no_module_reaches_into_another_modules_private_names():
    ours = [p for pkg in PACKAGES for p in sorted((ROOT / "src" / pkg / pkg).rglob("*.py"))]
    defined = {p: private_names(p) for p in ours}
    wrong = []
    for p in ours:
        theirs = set().union(*(names for q, names in defined.items() if q != p))
        wrong += private_uses(p, theirs)
    assert not wrong, "private names read across modules:\n" + "\n".join(wrong)


def test_the_private_name_check_can_fail(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from hic_common.model import _erd\n\ndef g(robot):\n    return robot._base\n")
    assert len(private_uses(f, {"_base"})) == 2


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


def test_a_named_command_loads_only_its_own_module():
    """``hic param`` (a call a user makes often, and every `hic param` of the tests) imports the parameter
    command and what it needs, not the analysis' or the bag tools' modules nor Pinocchio; every command is
    still reachable by name, with its own help."""
    import subprocess
    import sys

    from hic_tools.cli import COMMANDS

    probe = ("import sys\nfrom hic_tools.cli import main\ntry:\n    main(sys.argv[1:])\nexcept SystemExit:\n"
             "    pass\nprint(sorted(m for m in sys.modules if m.startswith(('hic_tools.', 'pinocchio'))))")
    loaded = subprocess.run([sys.executable, "-c", probe, "param", "--help"], capture_output=True, text=True,
                            check=True).stdout.splitlines()[-1]
    assert "hic_tools.cli.param" in loaded, loaded
    for heavy in ("hic_tools.analysis", "hic_tools.bags", "hic_tools.supervisor.run", "hic_tools.view", "pinocchio"):
        assert heavy not in loaded, (heavy, loaded)
    for name in COMMANDS:
        r = subprocess.run([sys.executable, "-m", "hic_tools.cli", name, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and r.stdout.startswith(f"usage: hic {name}"), (name, r.stdout, r.stderr)

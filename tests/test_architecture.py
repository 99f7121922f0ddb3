"""The layering of xsarm_twist, read from the source with ``ast`` (nothing is imported).

The rules (docs/architecture.md):

- no import cycle among xsarm_twist modules, counting imports inside functions too;
- ``core``, ``sim`` and ``analysis`` reach (directly or through other xsarm_twist modules) neither
  ``xsarm_twist.ros`` nor ``xsarm_twist.commands``, and require no ROS package;
- ``core`` reaches neither ``sim`` nor ``analysis`` (``sim`` imports ``core``, never the reverse);
- ``ros`` and ``analysis`` sit side by side: ``ros`` reaches no ``analysis`` module;
- only ``xsarm_twist.ros`` requires ROS packages (rclpy, message and interface packages, ...).

An import inside a ``try:`` whose handler catches ImportError is optional (the code runs without
it, like the ament-index look-up in ``resources``) and does not count as requiring that package.
Imports under ``if TYPE_CHECKING:`` never run and are skipped.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import xsarm_twist

PACKAGE_DIR = Path(xsarm_twist.__file__).resolve().parent
PACKAGE = PACKAGE_DIR.name

ROS_PACKAGES = frozenset({
    "rclpy", "rcl_interfaces", "rosidl_runtime_py", "rosidl_parser", "rosidl_runtime_c", "tf2_ros", "tf2_py",
    "ament_index_python", "launch", "launch_ros", "rosbag2_py", "message_filters", "rosgraph_msgs",
    "builtin_interfaces", "unique_identifier_msgs",
})
"""ROS 2 packages by name; besides these, any ``*_msgs``, ``*_srvs`` or ``*_interfaces`` package."""


def is_ros_package(top: str) -> bool:
    return top in ROS_PACKAGES or top.endswith(("_msgs", "_srvs", "_interfaces")) or top.startswith("rosidl")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    names = []
    if handler.type is None:
        return True
    for node in ast.walk(handler.type):
        if isinstance(node, ast.Name):
            names.append(node.id)
    return any(n in ("ImportError", "ModuleNotFoundError", "Exception", "BaseException") for n in names)


def _imports(module: str) -> list[tuple[str, bool]]:
    """Return (imported name, optional) for every import statement in a module, resolved to absolute."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_pkg = path.name == "__init__.py"
    found: list[tuple[str, bool]] = []

    def visit(node: ast.AST, optional: bool) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.dump(node.test):
            for child in node.orelse:
                visit(child, optional)
            return
        if isinstance(node, ast.Try):
            guarded = optional or any(_catches_import_error(h) for h in node.handlers)
            for child in node.body:
                visit(child, guarded)
            for child in node.handlers + node.orelse + node.finalbody:
                visit(child, optional)
            return
        if isinstance(node, ast.Import):
            found.extend((alias.name, optional) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_pkg else module.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # `from pkg import submodule` imports the submodule
                sub = f"{target}.{alias.name}"
                found.append((sub if sub in MODULES else target, optional))
        for child in ast.iter_child_nodes(node):
            visit(child, optional)

    visit(tree, False)
    return found


IMPORTS = {m: _imports(m) for m in MODULES}
GRAPH = {m: sorted({name for name, _ in IMPORTS[m] if name in MODULES and name != m}) for m in MODULES}


def required_ros(module: str) -> list[str]:
    return sorted({name for name, optional in IMPORTS[module] if not optional and is_ros_package(name.split(".")[0])})


def reachable(start: str) -> dict[str, list[str]]:
    """Every xsarm_twist module reachable from ``start``, with one import path to it."""
    paths = {start: [start]}
    todo = [start]
    while todo:
        m = todo.pop()
        for n in GRAPH[m]:
            if n not in paths:
                paths[n] = paths[m] + [n]
                todo.append(n)
    return paths


def find_cycles() -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                connect(w)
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

    for v in MODULES:
        if v not in index:
            connect(v)
    return cycles


def layer_modules(layer: str) -> list[str]:
    prefix = f"{PACKAGE}.{layer}"
    return [m for m in MODULES if m == prefix or m.startswith(prefix + ".")]


# ----------------------------------------------------------------------------------------- the reader


def test_the_reader_sees_the_package():
    """Guards the checks below against reading nothing: the layers exist and edges are found."""
    for layer in ("core", "sim", "analysis", "ros", "commands"):
        assert len(layer_modules(layer)) >= 2, layer
    assert f"{PACKAGE}.core.urdf" in GRAPH[f"{PACKAGE}.core.model"]  # a relative import
    assert f"{PACKAGE}.core.servo.dynamixel" in GRAPH[f"{PACKAGE}.core.servo.bank"]  # `from pkg import module`
    assert f"{PACKAGE}.core.safe_yaml" in GRAPH[f"{PACKAGE}.sim.configs"]  # sim imports core
    assert "rclpy" in {n.split(".")[0] for m in layer_modules("ros") for n, _ in IMPORTS[m]}
    assert required_ros(f"{PACKAGE}.resources") == []  # its ament look-up is optional


def test_the_reader_finds_a_planted_cycle(monkeypatch):
    monkeypatch.setitem(GRAPH, f"{PACKAGE}.core.urdf", GRAPH[f"{PACKAGE}.core.urdf"] + [f"{PACKAGE}.core.model"])
    assert [f"{PACKAGE}.core.model", f"{PACKAGE}.core.urdf"] in find_cycles()


# ----------------------------------------------------------------------------------------- the rules


def test_no_import_cycle():
    assert find_cycles() == []


@pytest.mark.parametrize(
    "layer",
    [
        "core",
        "sim",
        "analysis",
    ],
)
def test_pure_layers_reach_neither_ros_nor_commands(layer):
    bad = {}
    for start in layer_modules(layer):
        for m, path in reachable(start).items():
            if m.startswith((f"{PACKAGE}.ros", f"{PACKAGE}.commands")) or required_ros(m):
                bad.setdefault(start, " -> ".join(path) + (f" (requires {required_ros(m)})" if required_ros(m) else ""))
    assert bad == {}


def test_core_reaches_neither_sim_nor_analysis():
    bad = {}
    for start in layer_modules("core"):
        for m, path in reachable(start).items():
            if m.startswith((f"{PACKAGE}.sim", f"{PACKAGE}.analysis")):
                bad.setdefault(start, " -> ".join(path))
    assert bad == {}


def test_ros_reaches_no_analysis_module():
    bad = {}
    for start in layer_modules("ros"):
        for m, path in reachable(start).items():
            if m.startswith(f"{PACKAGE}.analysis"):
                bad.setdefault(start, " -> ".join(path))
    assert bad == {}


def test_the_core_rule_catches_a_planted_import(monkeypatch):
    monkeypatch.setitem(GRAPH, f"{PACKAGE}.core.safety", GRAPH[f"{PACKAGE}.core.safety"] + [f"{PACKAGE}.sim.configs"])
    with pytest.raises(AssertionError):
        test_core_reaches_neither_sim_nor_analysis()


def test_outside_ros_only_commands_still_require_ros_packages():
    """Today's exceptions to the next rule, named, so that a new one is not hidden by its xfail."""
    outside = {m: required_ros(m) for m in MODULES if not m.startswith(f"{PACKAGE}.ros")}
    offenders = {m for m, pkgs in outside.items() if pkgs}
    assert offenders <= {m for m in layer_modules("commands")}, offenders


def test_only_the_ros_layer_requires_ros_packages():
    outside = {m: required_ros(m) for m in MODULES if not m.startswith(f"{PACKAGE}.ros")}
    assert {m: pkgs for m, pkgs in outside.items() if pkgs} == {}

"""The runtime packages form layers: no import goes up a layer or across to a peer, and no modules import each other.

The layers are written down in docs/architecture.md ("Layers"). Every import
counts, function-local ones too: an import deferred into a function to dodge
a cycle is still a cycle. The walk reads the source with :mod:`ast`; nothing
is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: package or sub-package → layer. A module belongs to the longest name here that it starts with; it may import
#: its own (sub-)package and any of a lower layer, nothing else. Inside catchwater_game the rules are a value
#: (no ROS), the server and the players are peers that never import each other, and the operations (the
#: ``catchwater`` command, the session runner, the launcher, the doctor) sit on top.
LAYERS = {
    "catchwater_msgs_py": 0,
    "catchwater_model": 1,
    "catchwater_trust": 2,
    "catchwater_sim": 3,
    "viz": 3,
    "catchwater_bag": 3,
    "catchwater_game.rules": 4.0,
    "catchwater_game.server": 4.1,
    "catchwater_game.players": 4.1,
    "catchwater_game.ops": 4.2,
}
#: Imports the pure part model must not make: it runs anywhere, without a ROS installation.
ROS_MODULES = ("rclpy", "rcl_interfaces", "catchwater_msgs", "geometry_msgs", "sensor_msgs", "std_msgs")
#: Generated code (the ROS interface package's sources), not written by hand.
SKIPPED = ("catchwater_msgs_py/interfaces",)


def owner(name: str, layers) -> str | None:
    """The entry of ``layers`` that module ``name`` belongs to: the longest that is ``name`` or a prefix of it."""
    found = [key for key in layers if name == key or name.startswith(key + ".")]
    return max(found, key=len) if found else None


def module_files(root: Path, packages) -> dict[str, Path]:
    """Dotted module name → source file, for every module of ``packages`` under ``root``."""
    found = {}
    for package in {p.split(".")[0] for p in packages}:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root)
            if any(rel.as_posix().startswith(s) for s in SKIPPED):
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def imports_of(name: str, path: Path, modules) -> set[str]:
    """Every module ``name`` imports (absolute names); ``from pkg import sub`` counts as importing ``pkg.sub``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                out.add(sub if sub in modules else source)
    out.discard(name)
    return out


def import_graph(root: Path, packages) -> dict[str, set[str]]:
    modules = module_files(root, packages)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def layer_violations(graph, layers) -> list[str]:
    """``importer -> imported`` for each import of a package from the same or a higher layer than the importer's."""
    bad = []
    for name, targets in sorted(graph.items()):
        own = owner(name, layers)
        if own is None:
            continue
        for target in sorted(targets):
            top = owner(target, layers)
            if top is not None and top != own and layers[top] >= layers[own]:
                bad.append(f"{name} (layer {layers[own]}) -> {target} (layer {layers[top]})")
    return bad


def cycles(graph) -> list[list[str]]:
    """The strongly connected components of more than one module among the project's own modules (Tarjan)."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v] & graph.keys()):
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


def test_no_import_goes_up_a_layer_or_across_to_a_peer():
    graph = import_graph(ROOT, LAYERS)
    assert len(graph) > 50, "the walk found too few modules to be looking at the project"
    assert layer_violations(graph, LAYERS) == []


def test_no_import_cycle_between_modules():
    assert cycles(import_graph(ROOT, LAYERS)) == []


def test_the_part_model_imports_no_ros():
    graph = import_graph(ROOT, ["catchwater_model"])
    ros = [f"{m} -> {t}" for m, ts in sorted(graph.items()) for t in sorted(ts) if t.split(".")[0] in ROS_MODULES]
    assert ros == []


def test_every_runtime_package_has_a_layer():
    packaged = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests"}
    assert packaged == {key.split(".")[0] for key in LAYERS}
    game = {f"catchwater_game.{p.parent.name}" for p in (ROOT / "catchwater_game").glob("*/__init__.py")}
    assert game == {key for key in LAYERS if key.startswith("catchwater_game.")}
    loose = [p.name for p in (ROOT / "catchwater_game").glob("*.py") if p.name != "__init__.py"]
    assert loose == [], "every module of catchwater_game belongs to one of its sub-packages"


def test_players_and_server_never_import_each_other_and_neither_imports_operations():
    graph = import_graph(ROOT, LAYERS)
    crossing = [
        f"{m} -> {t}"
        for m, ts in sorted(graph.items())
        for t in sorted(ts)
        if (owner(m, LAYERS), owner(t, LAYERS))
        in {
            ("catchwater_game.players", "catchwater_game.server"),
            ("catchwater_game.server", "catchwater_game.players"),
            ("catchwater_game.players", "catchwater_game.ops"),
            ("catchwater_game.server", "catchwater_game.ops"),
            ("catchwater_game.rules", "catchwater_game.server"),
            ("catchwater_game.rules", "catchwater_game.players"),
        }
    ]
    assert crossing == []


def test_the_rules_import_no_ros():
    graph = import_graph(ROOT, ["catchwater_game"])
    rules = {m: ts for m, ts in graph.items() if owner(m, LAYERS) == "catchwater_game.rules"}
    assert rules, "the walk found no rules modules"
    ros = [f"{m} -> {t}" for m, ts in sorted(rules.items()) for t in sorted(ts) if t.split(".")[0] in ROS_MODULES]
    assert ros == []


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_walk_catches_an_upward_import_a_peer_import_and_a_cycle(tmp_path):
    _write(
        tmp_path,
        {
            "low/__init__.py": "",
            "low/a.py": "def f():\n    from high import c\n",  # deferred, still upward
            "mid1/__init__.py": "",
            "mid1/b.py": "from mid2 import d\nfrom low import a\n",
            "mid2/__init__.py": "",
            "mid2/d.py": "from . import e\n",
            "mid2/e.py": "from .d import thing\n",
            "high/__init__.py": "",
            "high/c.py": "import low.a\n",
            "high/inner/__init__.py": "",
            "high/inner/f.py": "from high.outer import g\n",  # a sub-package importing a higher one
            "high/outer/__init__.py": "",
            "high/outer/g.py": "from high.inner import f\n",
        },
    )
    layers = {"low": 0, "mid1": 1, "mid2": 1, "high": 2, "high.inner": 2.1, "high.outer": 2.2}
    graph = import_graph(tmp_path, layers)
    assert graph["mid2.d"] == {"mid2.e"} and graph["mid2.e"] == {"mid2.d"}
    assert layer_violations(graph, layers) == [
        "high.inner.f (layer 2.1) -> high.outer.g (layer 2.2)",
        "low.a (layer 0) -> high.c (layer 2)",
        "mid1.b (layer 1) -> mid2.d (layer 1)",
    ]
    assert cycles(graph) == [["high.c", "low.a"], ["high.inner.f", "high.outer.g"], ["mid2.d", "mid2.e"]]


def test_tests_import_their_support_one_way():
    """No ``sys.path`` edits in the tests and no test module imported by another or by a benchmark (which may
    put tests/ on its path for the support modules): support lives in modules of its own."""
    tests = ROOT / "tests"
    edits, crossed = [], []
    for path in sorted([*tests.rglob("*.py"), *(ROOT / "bench").glob("*.py")]):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if (
                path.is_relative_to(tests)
                and isinstance(node, ast.Attribute)
                and node.attr in ("insert", "append")
                and ast.unparse(node.value) == "sys.path"
            ):
                edits.append(f"{path.relative_to(ROOT)}:{node.lineno}")
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("test_"):
                crossed.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {node.module}")
            if isinstance(node, ast.Import):
                crossed += [
                    f"{path.relative_to(ROOT)}:{node.lineno} imports {a.name}"
                    for a in node.names
                    if a.name.startswith("test_")
                ]
    assert edits == [] and crossed == []

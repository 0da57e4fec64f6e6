"""The shape of the code: no import cycle between the project's modules (every import
statement read, function-level ones included), the core (acjax, plants) independent of the
orchestrator, curated public APIs, short functions, and a command
line that parses without importing jax."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("acjax", "orchestrator", "plants", "scenarios")
MAX_FUNCTION_LINES = 100


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _lazy_map(tree: ast.Module) -> dict[str, str]:
    """A package's lazily exported names -> the module that defines each (the dict literal
    of its ``lazy_exports`` call or its ``_EXPORTS``)."""
    out: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and isinstance(value, ast.Constant):
                    target = str(value.value).partition(":")[0]
                    if target in MODULES:
                        out[str(key.value)] = target
    return out


def _edges() -> dict[str, set[str]]:
    trees = {name: ast.parse(path.read_text()) for name, path in MODULES.items()}
    lazy = {n: _lazy_map(t) for n, t in trees.items() if MODULES[n].stem == "__init__"}
    edges: dict[str, set[str]] = {name: set() for name in MODULES}
    for name, tree in trees.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                edges[name] |= {a.name for a in node.names if a.name in MODULES}
            elif isinstance(node, ast.ImportFrom) and node.module in MODULES:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    if sub in MODULES:
                        edges[name].add(sub)
                    elif alias.name in lazy.get(node.module, {}):
                        edges[name] |= {node.module, lazy[node.module][alias.name]}
                    else:
                        edges[name].add(node.module)
    for package, names in lazy.items():
        edges[package] |= set(names.values()) - {package}
    return {k: v - {k} for k, v in edges.items()}


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycle_between_the_projects_modules():
    edges = _edges()
    assert sum(map(len, edges.values())) > 200  # the graph was read
    assert _cycle(edges) is None, " -> ".join(_cycle(edges) or [])


def test_the_cycle_check_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_core_imports_nothing_from_the_orchestrator():
    edges = _edges()
    for name, targets in edges.items():
        if name.split(".")[0] in ("acjax", "plants", "scenarios"):
            assert not [t for t in targets if t.startswith("orchestrator")], name
    text = "\n".join(p.read_text() for n, p in MODULES.items() if not n.startswith("orch"))
    assert not re.search(r"^\s*(from|import) orchestrator", text, re.M)


#: The project's areas, lowest first: each imports only areas before it (the plant models
#: stand alone; the core builds on them; the LLM client, the run options and the run's time
#: profile sit below the log, the agents' machinery below the studies and the designers that
#: use it)
LAYERS = ("plants", "scenarios", "acjax", "orchestrator.llm", "orchestrator.options",
          "orchestrator.timing", "orchestrator.log", "orchestrator.agents", "orchestrator.studies",
          "orchestrator.linear", "orchestrator.paper", "orchestrator.controleval",
          "orchestrator.cli", "orchestrator")  # fmt: skip


def _area(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "orchestrator" and len(parts) > 1 else parts[0]


def _upward(edges: dict[str, set[str]]) -> list[str]:
    """The imports from an area of one at its level or above it (by LAYERS)."""
    rank = {area: i for i, area in enumerate(LAYERS)}
    return sorted(f"{a} -> {b}" for a, targets in edges.items() for b in targets
                  if _area(a) != _area(b) and rank[_area(b)] >= rank[_area(a)])  # fmt: skip


def test_every_import_between_areas_points_down_the_layers():
    edges = _edges()
    assert {_area(m) for m in MODULES} == set(LAYERS)  # every area has its layer
    assert not _upward(edges)
    assert _upward({"acjax._x": {"plants._y"}, "plants": {"acjax.errors"}}) == [
        "plants -> acjax.errors"
    ]


@pytest.mark.parametrize("package", ["acjax", "orchestrator", "plants"])
def test_public_api_is_curated_sorted_and_resolves(package):
    module = __import__(package)
    names = module.__all__
    assert len(names) <= 40 and names == sorted(names)
    for name in names:
        assert getattr(module, name) is not None, name


def test_every_subpackage_has_a_one_line_docstring():
    for name, path in MODULES.items():
        if name.startswith("orchestrator.") and path.stem == "__init__":
            doc = ast.get_docstring(ast.parse(path.read_text()))
            assert doc and "\n" not in doc, name


def test_no_function_is_longer_than_a_screen():
    long = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {lines} lines")
    assert not long


def _private_imports(tree: ast.Module) -> list[str]:
    """The imports in ``tree`` of a private module or name of the core (acjax, plants)."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        for full in names:
            parts = full.split(".")
            if parts[0] in ("acjax", "plants") and any(p.startswith("_") for p in parts[1:]):
                found.append(full)
    return found


#: The one module of the core that only the project's other packages import: the plumbing
#: they share (command-line options, lazy exports, formatting), not user API (no public
#: submodule, no reference page)
INTERNAL = "acjax.internal"


def _bench_trees() -> dict[str, ast.Module]:
    return {f"bench.{p.stem}": ast.parse(p.read_text()) for p in (ROOT / "bench").glob("*.py")}


def test_the_orchestrator_and_bench_import_only_public_names_of_the_core():
    trees = {n: ast.parse(p.read_text()) for n, p in MODULES.items() if n.startswith("orch")}
    trees |= _bench_trees()
    assert len(trees) > 60
    private = {name: [f for f in _private_imports(tree) if not f.startswith(INTERNAL)]
               for name, tree in trees.items()}  # fmt: skip
    bad = {name: found for name, found in private.items() if found}
    assert not bad
    import acjax

    assert INTERNAL.split(".")[1] not in acjax.SUBMODULES and INTERNAL in MODULES
    planted = ast.parse("from acjax._limit import best_input\nfrom acjax import _args\n")
    assert _private_imports(planted) == ["acjax._limit", "acjax._limit.best_input",
                                         "acjax._args"]  # fmt: skip


def test_the_product_imports_neither_tests_nor_bench():
    trees = {n: ast.parse(p.read_text()) for n, p in MODULES.items()} | _bench_trees()
    found = []
    for name, tree in trees.items():
        for node in ast.walk(tree):
            targets = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                       [node.module or ""] if isinstance(node, ast.ImportFrom) else [])  # fmt: skip
            found += [f"{name}: {t}" for t in targets if t.split(".")[0] == "tests"
                      or (t.split(".")[0] == "bench" and not name.startswith("bench"))]  # fmt: skip
    assert not found


def test_no_exported_name_is_shadowed_by_a_submodule():
    # importing package.name as a module rebinds package.name to it: an exported function
    # of that name would then turn into the module, depending on what was imported first
    clashes = []
    for name, path in MODULES.items():
        if path.stem == "__init__":
            exported = _lazy_map(ast.parse(path.read_text()))
            clashes += [f"{name}.{e}" for e, target in exported.items()
                        if f"{name}.{e}" in MODULES and target != f"{name}.{e}"]  # fmt: skip
    assert not clashes


def test_every_public_submodule_is_curated_and_resolves():
    import importlib

    import acjax

    for sub in acjax.SUBMODULES:
        module = importlib.import_module(f"acjax.{sub}")
        assert getattr(acjax, sub) is module
        assert module.__doc__ and module.__all__ == sorted(module.__all__), sub
        for name in module.__all__:
            assert getattr(module, name) is not None, (sub, name)


def test_the_cli_names_agree_with_the_registries():
    from acjax._controllers import CONTROLLER_KINDS
    from acjax._loopcontrollers import LOOP_CONTROLLERS
    from acjax._metrics import PROFILES
    from acjax._names import LOOP_CONTROLLER_NAMES, PROFILE_NAMES, SOLVER_NAMES
    from acjax._solvers import SOLVERS

    assert CONTROLLER_KINDS == ("P", "PI", "PD", "PID", "FSF")
    assert tuple(PROFILES) == PROFILE_NAMES and tuple(SOLVERS) == SOLVER_NAMES
    assert tuple(LOOP_CONTROLLERS) == LOOP_CONTROLLER_NAMES
    from orchestrator.cli import common as cli
    from orchestrator.linear import task

    assert cli.LOOP_FAMILIES == task.DEFAULT_CONTROLLERS
    assert cli.LOOP_MAX_ITERATIONS == task.DEFAULT_MAX_ITERATIONS


@pytest.mark.parametrize(
    ("argv", "code"),
    [(["--help"], 0), (["run", "--help"], 0), (["controleval", "--help"], 0),
     (["run", "--plant", "nosuch"], 2), (["simulate", "--plant", "dc_motor"], 2)],
)  # fmt: skip
def test_help_and_usage_errors_import_no_jax(argv, code):
    script = (
        "import sys\nfrom acjax.cli import main\n"
        f"rc = main({argv!r})\n"
        "heavy = [m for m in ('jax', 'numpy', 'httpx', 'orchestrator.paper') if m in sys.modules]\n"
        "print('HEAVY', heavy, file=sys.stderr)\nsys.exit(rc)\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)  # fmt: skip
    assert proc.returncode == code, proc.stderr
    assert "HEAVY []" in proc.stderr


def test_every_command_comes_from_an_entry_point():
    from acjax.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name in ("simulate", "bench", "plants", "baseline", "run", "sweep", "controleval",
                 "report", "compare", "log", "serve-local"):  # fmt: skip
        assert name in commands


def _command_tree():
    """Every parser of ``acjax``'s command tree, with its command path."""
    import argparse

    from acjax.cli import build_parser

    def walk(parser, path):
        yield path, parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from walk(sub, [*path, name])

    return list(walk(build_parser(), ["acjax"]))


def test_every_commands_help_ends_with_examples():
    tree = _command_tree()
    assert len(tree) > 20  # the whole tree was walked
    missing = []
    for path, parser in tree:
        help_text = parser.format_help().rstrip()
        tail = help_text[help_text.rfind("examples:"):]
        lines = [line.strip() for line in tail.splitlines()[1:]]
        typed = re.compile(r"^([A-Z_]+=\S+ )?acjax |^--")  # a command, or its next line
        if "examples:" not in help_text or not lines or not all(map(typed.match, lines)):
            missing.append(" ".join(path))
    assert not missing

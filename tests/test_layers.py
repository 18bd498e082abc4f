"""The package's layers, read from the source with `ast`: no import cycle, no upward import,
the environment read in one module, and `import jaxosc` without side effects.

Every `import` and `from ... import` of a jaxosc module counts, wherever it stands: at module
level, inside a function (it runs when the function does, so it is as much a dependency as one
at the top; a function-level import only delays loading a heavy module) and under
`TYPE_CHECKING`. Names loaded by `importlib` from strings (the package's lazy names, the
command dispatcher) are not seen; the facade `jaxosc/__init__.py` is above every layer.
"""

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "jaxosc"

# Bottom to top (docs/architecture.md). A unit is a subpackage or a top-level module; a module
# may import its own unit and any unit of a lower layer, never a unit of its own layer or above.
COMMANDS = ("__main__",) + tuple(
    p.stem for p in sorted(PACKAGE.glob("*.py")) if not p.stem.startswith("_")
)
LAYERS = (
    ("_version", "_errors"),
    ("_settings",),
    ("_timings", "_lapack", "_fastmath"),
    ("io", "model"),
    ("_stored",),
    ("engine",),
    ("continuation",),
    ("analyses",),
    ("averaging",),
    ("orbits", "harmonic", "chart", "inverse"),
    ("integrity",),
    ("_info",),
    ("plots",),
    ("cli",),
    COMMANDS,
    ("__init__",),
)
RANK = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
TREES = {m: ast.parse(p.read_text(), filename=str(p)) for m, p in MODULES.items()}


def _unit(module: str) -> str:
    parts = module.split(".")
    return "__init__" if len(parts) == 1 else parts[1]


def _imports(module: str, path: Path, tree=None):
    """`(target module, line)` of every jaxosc import in `path`."""
    tree = ast.parse(path.read_text(), filename=str(path)) if tree is None else tree
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "jaxosc":
                    yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "jaxosc":
                continue
            for alias in node.names:  # `from . import _x` imports the module `_x`
                sub = f"{target}.{alias.name}"
                yield (sub if sub in MODULES else target), node.lineno


EDGES = {m: sorted(set(_imports(m, p, TREES[m]))) for m, p in MODULES.items()}


def _where(module: str, line: int) -> str:
    return f"{MODULES[module].relative_to(ROOT)}:{line}"


def test_every_unit_has_a_layer():
    units = {_unit(m) for m in MODULES}
    assert not units - set(RANK), f"units without a layer in LAYERS: {sorted(units - set(RANK))}"


def test_no_upward_import():
    wrong = []
    for module, targets in EDGES.items():
        own = _unit(module)
        for target, line in targets:
            unit = _unit(target)
            if unit != own and RANK[unit] >= RANK[own]:
                wrong.append(f"{_where(module, line)}: {own} (layer {RANK[own]}) imports {target}")
    assert not wrong, "imports of the same or a higher layer:\n" + "\n".join(wrong)


def _graph():
    """Module → imported modules, with the packages Python initialises on the way (`from
    ..engine._shard import x` runs `engine/__init__.py` too; the importer's own packages are
    being initialised already)."""
    graph = {}
    for module, targets in EDGES.items():
        mine = module.split(".")
        ancestors = {".".join(mine[:i]) for i in range(1, len(mine) + 1)}
        out = {}
        for target, line in targets:
            parts = target.split(".")
            for i in range(1, len(parts) + 1):
                name = ".".join(parts[:i])
                if name in MODULES and name not in ancestors and name != module:
                    out.setdefault(name, line)
        graph[module] = out
    return graph


def _cycles(graph):
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph)))
    try:
        for v in graph:
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return found


def test_no_import_cycle():
    graph = _graph()
    lines = []
    for component in _cycles(graph):
        lines.append(" <-> ".join(component))
        for module in component:
            for target, line in graph[module].items():
                if target in component:
                    lines.append(f"  {_where(module, line)} imports {target}")
    assert not lines, "import cycles:\n" + "\n".join(lines)


# Within cli/, bottom to top (docs/architecture.md, "The command layer"): the shared machinery
# one concern a module, each importing only the modules before it; `_common` re-exports them
# all and the commands sit above.
CLI_ORDER = (
    "_interrupt",
    "_watchdog",
    "_parsing",
    "_budget",
    "_flags",
    "_params_args",
    "_run",
    "_output",
    "_devices",
    "_worker",
    "_lifecycle",
    "_dispatch",
    "_common",
)


def test_cli_modules_import_downward():
    rank = {f"jaxosc.cli.{m}": i for i, m in enumerate(CLI_ORDER)}
    assert set(rank) <= set(MODULES), sorted(set(rank) - set(MODULES))
    wrong = []
    for module, targets in EDGES.items():
        if _unit(module) != "cli":
            continue
        for target, line in targets:
            if target not in rank or target == module:
                continue
            if module not in rank:  # a command, or the package: anything of the machinery
                continue
            if rank[target] >= rank[module]:
                wrong.append(f"{_where(module, line)}: {module} imports {target}")
    assert not wrong, "cli modules importing upward:\n" + "\n".join(wrong)


def test_the_checks_can_fail():
    # A cycle and an upward import made up here are found, with their file and line.
    graph = {"a": {"b": 3}, "b": {"c": 5}, "c": {"a": 7}, "d": {"a": 1}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert RANK["engine"] < RANK["continuation"] < RANK["cli"]
    assert _unit("jaxosc.engine._shard") == "engine" and _unit("jaxosc") == "__init__"
    found = dict(_imports("jaxosc.engine._shard", MODULES["jaxosc.engine._shard"]))
    assert "jaxosc._stored" in found


def _reads_environment(tree) -> list[int]:
    """Lines of a module's `tree` that touch `os.environ`, `os.getenv` or `os.putenv`."""
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in ("environ", "getenv", "putenv"):
            lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module == "os":
            if any(a.name in ("environ", "getenv", "putenv") for a in node.names):
                lines.append(node.lineno)
    return lines


def test_environment_is_read_in_one_module():
    others = {
        _where(m, line)
        for m, tree in TREES.items()
        if m != "jaxosc._settings"
        for line in _reads_environment(tree)
    }
    assert not others, "environment read outside jaxosc/_settings.py: " + ", ".join(sorted(others))
    assert _reads_environment(TREES["jaxosc._settings"])


def test_library_errors_are_not_phrased_as_flags():
    # Messages of the library (below cli/) name arguments and variables, not command-line flags.
    wrong = []
    for module, tree in TREES.items():
        if RANK[_unit(module)] >= RANK["cli"]:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None:
                for const in ast.walk(node.exc):
                    if isinstance(const, ast.Constant) and isinstance(const.value, str):
                        if " --" in f" {const.value}" and "--xla" not in const.value:
                            wrong.append(f"{_where(module, node.lineno)}: {const.value!r}")
    assert not wrong, "library errors phrased as flags:\n" + "\n".join(wrong)


_PROBE = """
import json, os, signal, sys
before, hook = dict(os.environ), sys.unraisablehook
# the handler the process started with: Python's default, or SIG_IGN when it was started in
# the background of a shell (an ignored SIGINT is inherited)
handler = signal.getsignal(signal.SIGINT)
sys.argv[0] = os.path.join(os.path.dirname(sys.executable), "jaxosc")  # as the console script

def state():
    return {{
        "sigint_kept": signal.getsignal(signal.SIGINT) is handler,
        "hook_kept": sys.unraisablehook is hook,
        "environment_kept": dict(os.environ) == before,
        "jax_loaded": "jax" in sys.modules,
        "interrupt_loaded": "jaxosc.cli._interrupt" in sys.modules,
    }}

import jaxosc
bare = state()
for name in {names!r}:
    __import__(name)
print(json.dumps([bare, state()]))
"""


def test_import_jaxosc_has_no_side_effects():
    # A fresh process that looks like the `jaxosc` console script's (a command's process): the
    # package, then every subpackage and command module, change neither the SIGINT handler,
    # nor the unraisable-exception hook, nor the environment (XLA_FLAGS unset to begin with).
    packages = sorted(m for m, p in MODULES.items() if p.name == "__init__.py" and m != "jaxosc")
    names = packages + [f"jaxosc.{c}" for c in COMMANDS if c != "__main__"]
    done = subprocess.run(
        [sys.executable, "-c", _PROBE.format(names=names)],
        capture_output=True,
        text=True,
        env={k: v for k, v in os.environ.items() if k != "XLA_FLAGS"},
        cwd=ROOT,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    bare, everything = json.loads(done.stdout.strip().splitlines()[-1])
    assert bare == {
        "sigint_kept": True,
        "hook_kept": True,
        "environment_kept": True,
        "jax_loaded": False,
        "interrupt_loaded": False,
    }
    assert everything["jax_loaded"]  # the subpackages load JAX, and still change nothing
    assert everything["sigint_kept"] and everything["hook_kept"]
    assert everything["environment_kept"]

"""The import arrows of docs/ARCHITECTURE.md, one layer per folder, checked transitively.

Every module of `offboard/` and `sitl/` belongs to exactly one layer; a layer may import
(directly or through any chain of first-party modules, lazy imports inside functions and the
bodies of `if TYPE_CHECKING:` included) only the first-party layers listed for it, and the pure
layers only the pure externals. No file is exempt by name: a re-export counts like any other
import. Each rule is the folder README's "allowed imports" (docs/ARCHITECTURE.md collects them):

    base       offboard (the package), types, frames, errors: pure
    safety     offboard.safety: types and frames, math and dataclasses only
    control    offboard.control: base, safety (the envelope), numpy; pure
    baselines  offboard.baselines: base, control, safety; pure (the PnP solver is injected)
    dialect    offboard.dialect: the autopilots' tables; pure
    config     offboard.config: schema and TOML layering; builds the core's typed parameters
    link       offboard.link: base, dialect, safety.watchdog, baselines.setpoints; never
               control, config, runtime, logs, vision
    vision     offboard.vision: base, config (and what it builds on); never link, runtime, logs
    logs       offboard.logs: base, config, control, safety, vision; never link, runtime
    runtime    offboard.runtime: all of the above; never commands, cli, sitl
    commands   offboard.commands: all of offboard but the cli
    cli        offboard.cli: on top
    vehicle    sitl (outside sitl.harness): the simulated vehicle, uses offboard.types/frames only
    harness    sitl.harness: flies the product on the vehicle, may import everything
Nothing imports tools/.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# external modules the pure layers may use: numerics, no I/O, no clock, no config files
PURE_EXTERNAL = ("__future__", "math", "cmath", "dataclasses", "typing", "collections", "enum",
                 "functools", "itertools", "operator", "numbers", "abc", "numpy")
# an entry "x" covers x and its submodules, "=x" the module x alone (a package's __init__)
BASE = ("=offboard", "offboard.types", "offboard.frames", "offboard.errors")
SAFETY = ("offboard.safety",)
CONTROL = ("offboard.control",)
BASELINES = ("offboard.baselines",)
DIALECT = ("offboard.dialect",)
CORE = BASE + SAFETY + CONTROL + BASELINES + DIALECT   # everything the config layer builds on
CONFIG = ("offboard.config",)
LINK = ("offboard.link",)
VISION = ("offboard.vision",)
LOGS = ("offboard.logs",)
RUNTIME = ("offboard.runtime",)
COMMANDS = ("offboard.commands",)
CLI = ("offboard.cli",)
VEHICLE = ("sitl",)
HARNESS = ("sitl.harness",)
# the two pieces of the core the link uses: sample validation and the position targets' fields
LINK_USES = ("=offboard.safety", "offboard.safety.watchdog", "=offboard.baselines", "offboard.baselines.setpoints")


@dataclass(frozen=True)
class Layer:
    name: str
    members: tuple[str, ...]          # module prefixes (a prefix covers its submodules)
    may_import: tuple[str, ...]       # first-party prefixes allowed in the transitive closure
    pure: bool = False                # externals limited to `externals`
    excludes: tuple[str, ...] = ()    # member prefixes that belong to another layer
    externals: tuple[str, ...] = PURE_EXTERNAL   # the externals of a pure layer


LAYERS = (
    Layer("base", BASE, BASE, pure=True),
    Layer("safety", SAFETY, ("=offboard", "offboard.types", "offboard.frames") + SAFETY, pure=True,
          externals=("__future__", "math", "dataclasses")),
    Layer("control", CONTROL, BASE + SAFETY + CONTROL, pure=True),
    Layer("baselines", BASELINES, BASE + SAFETY + CONTROL + BASELINES, pure=True),
    Layer("dialect", DIALECT, BASE + DIALECT, pure=True),
    Layer("config", CONFIG, CORE + CONFIG),
    Layer("link", LINK, BASE + DIALECT + LINK_USES + LINK),
    Layer("vision", VISION, CORE + CONFIG + VISION),
    Layer("logs", LOGS, CORE + CONFIG + VISION + LOGS),
    Layer("runtime", RUNTIME, CORE + CONFIG + LINK + VISION + LOGS + RUNTIME),
    Layer("commands", COMMANDS, CORE + CONFIG + LINK + VISION + LOGS + RUNTIME + COMMANDS),
    Layer("cli", CLI, CORE + CONFIG + LINK + VISION + LOGS + RUNTIME + COMMANDS + CLI),
    Layer("vehicle", VEHICLE, ("=offboard", "offboard.types", "offboard.frames") + VEHICLE, excludes=HARNESS),
    Layer("harness", HARNESS, ("offboard", "sitl")),
)
# libraries one folder of the product wraps: nothing else in offboard/ imports them directly
WRAPPED_BY = {"cv2": "offboard.vision", "mavsdk": "offboard.link.mavsdk"}


def _under(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p[1:] if p.startswith("=") else (name == p or name.startswith(p + "."))
               for p in prefixes)


def layer_of(name: str, layers=LAYERS) -> Layer | None:
    """The most specific layer whose members cover module `name` (None: unassigned)."""
    best, best_len = None, -1
    for layer in layers:
        for p in layer.members:
            if _under(name, (p,)) and not _under(name, layer.excludes) and len(p.lstrip("=")) > best_len:
                best, best_len = layer, len(p.lstrip("="))
    return best


# ------------------------------------------------------------------ the import graph (ast)
def find_modules(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted name -> file for every .py under root/<package> (a package is its __init__)."""
    out = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            parts = list(f.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def _import_nodes(tree: ast.AST):
    """Every Import/ImportFrom in the file: module level, inside functions and inside
    `if TYPE_CHECKING:` (a type the module names is a dependency even when it is not loaded at
    run time); importlib.import_module("literal") counts as an import."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            yield ast.Import(names=[ast.alias(name=node.args[0].value)])


def _with_parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def direct_imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Modules that importing `name` executes directly (parent packages included)."""
    is_pkg = path.name == "__init__.py"
    out: set[str] = set()
    for node in _import_nodes(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.update(_with_parents(a.name))
            continue
        if node.level:
            base = name.split(".") if is_pkg else name.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        out.update(_with_parents(mod))
        for a in node.names:
            if f"{mod}.{a.name}" in modules:
                out.add(f"{mod}.{a.name}")
    out.discard(name)
    return out


def import_graph(root: Path, packages: tuple[str, ...]) -> dict[str, set[str]]:
    modules = find_modules(root, packages)
    graph = {n: direct_imports(n, p, modules) for n, p in modules.items()}
    for n in list(graph):  # importing a.b.c runs a and a.b first
        graph[n].update(p for p in _with_parents(n)[:-1] if p in modules)
    return graph


def closure(graph: dict[str, set[str]], start: str) -> dict[str, str | None]:
    """Everything `start` imports transitively -> the module it was reached from."""
    seen: dict[str, str | None] = {start: None}
    todo = [start]
    while todo:
        n = todo.pop()
        for m in sorted(graph.get(n, ())):
            if m not in seen:
                seen[m] = n
                if m in graph:  # externals are leaves: only first-party files are followed
                    todo.append(m)
    return seen


def _chain(seen: dict[str, str | None], end: str) -> str:
    path = [end]
    while seen[path[-1]] is not None:
        path.append(seen[path[-1]])
    return " -> ".join(reversed(path))


def violations(graph: dict[str, set[str]], layers=LAYERS, first_party: tuple[str, ...] = ("offboard", "sitl", "tools"),
               only: str | None = None) -> list[str]:
    """One line per forbidden import, with the chain that reaches it."""
    out = []
    for name in sorted(graph):
        layer = layer_of(name, layers)
        if layer is None:
            out.append(f"{name}: in no layer")
            continue
        if only is not None and layer.name != only:
            continue
        seen = closure(graph, name)
        for m in sorted(seen):
            if m == name:
                continue
            if _under(m, first_party):
                if not _under(m, layer.may_import) or (m in graph and layer_of(m, layers) is None):
                    out.append(f"{layer.name}: {_chain(seen, m)}")
            elif layer.pure and not _under(m, layer.externals):
                out.append(f"{layer.name} (pure): {_chain(seen, m)}")
    return out


@functools.cache
def graph() -> dict[str, set[str]]:
    """The project's import graph, parsed once, when a test first needs it (not at collection:
    each xdist worker collects)."""
    return import_graph(ROOT, ("offboard", "sitl"))


def test_every_module_is_in_a_layer_and_the_graph_is_real():
    g = graph()
    assert len(g) > 40
    assert "offboard.control.backstepping" in g and "sitl.harness.testing" in g
    assert [n for n in g if layer_of(n) is None] == []
    # every folder of the product has its own layer, so each README's rule is checked alone
    folders = {p.name for p in (ROOT / "offboard").iterdir() if (p / "__init__.py").exists()}
    assert {n for n in folders if layer_of(f"offboard.{n}").members == (f"offboard.{n}",)} == folders


@pytest.mark.parametrize("layer", [layer.name for layer in LAYERS])
def test_layer_imports_only_what_it_may_transitively(layer):
    bad = violations(graph(), only=layer)
    assert not bad, "forbidden imports:\n" + "\n".join(bad)


@pytest.mark.parametrize("library", sorted(WRAPPED_BY))
def test_a_wrapped_library_is_imported_by_its_folder_only(library):
    """cv2 only in offboard/vision, mavsdk only in offboard/link/mavsdk (direct imports: the
    other folders reach them through the wrapper's API)."""
    g = graph()
    users = sorted(n for n in g if n.startswith("offboard") and library in g[n]
                   and not _under(n, (WRAPPED_BY[library],)))
    assert users == []
    assert any(library in g[n] for n in g if _under(n, (WRAPPED_BY[library],)))


def test_importing_the_core_loads_nothing_else():
    """The same rule seen by the interpreter: after numpy and the pure stdlib, importing every
    pure module adds only core modules to sys.modules (no config, tomllib, clock or sockets)."""
    core = sorted(n for n in graph() if _under(n, CORE))
    code = textwrap.dedent(f"""
        import sys, importlib
        for m in {list(PURE_EXTERNAL)!r}:
            importlib.import_module(m)
        before = set(sys.modules)
        for m in {core!r}:
            importlib.import_module(m)
        print("\\n".join(sorted(set(sys.modules) - before)))
    """)
    new = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert new and all(_under(m, CORE) for m in new), sorted(m for m in new if not _under(m, CORE))


# ------------------------------------------------------------------ the checker itself
def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        f = root / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))


SYNTH_LAYERS = (
    Layer("core", ("=pkg", "pkg.core"), ("=pkg", "pkg.core"), pure=True),
    Layer("io", ("pkg.io",), ("=pkg", "pkg.core", "pkg.io")),
)


def _synthetic(tmp_path: Path, b_body: str) -> dict[str, set[str]]:
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/core/__init__.py": "",
        "pkg/core/a.py": "import math\nfrom pkg.core import b\n",
        "pkg/core/b.py": b_body,
        "pkg/io/__init__.py": "",
        "pkg/io/net.py": "import socket\nfrom pkg.core import a\n",
        "pkg/io/settings.py": "import tomllib\n",
    })
    return import_graph(tmp_path, ("pkg",))


def test_checker_passes_a_clean_package(tmp_path):
    graph = _synthetic(tmp_path, "from dataclasses import dataclass\nfrom typing import TYPE_CHECKING\n"
                                 "if TYPE_CHECKING:\n    from pkg.core import a\n")
    assert violations(graph, SYNTH_LAYERS, first_party=("pkg",)) == []


def test_checker_counts_an_import_under_type_checking(tmp_path):
    # a type named from the io layer is a dependency on it, loaded at run time or not
    graph = _synthetic(tmp_path, "from typing import TYPE_CHECKING\n"
                                 "if TYPE_CHECKING:\n    from pkg.io.settings import Settings\n")
    bad = violations(graph, SYNTH_LAYERS, first_party=("pkg",))
    assert "core: pkg.core.b -> pkg.io.settings" in bad
    assert "core: pkg.core.a -> pkg.core.b -> pkg.io.settings" in bad


def test_checker_sees_a_transitive_lazy_relative_import_of_the_io_layer(tmp_path):
    # a imports b (allowed); b imports the io layer lazily and relatively: a is guilty too
    graph = _synthetic(tmp_path, "def load():\n    from ..io import settings\n    return settings\n")
    bad = violations(graph, SYNTH_LAYERS, first_party=("pkg",))
    assert "core: pkg.core.a -> pkg.core.b -> pkg.io" in bad
    assert "core: pkg.core.a -> pkg.core.b -> pkg.io.settings" in bad
    assert "core (pure): pkg.core.a -> pkg.core.b -> pkg.io.settings -> tomllib" in bad
    assert not [b for b in bad if b.startswith("io")]


def test_checker_sees_io_modules_through_a_core_chain(tmp_path):
    graph = _synthetic(tmp_path, "import time\n")
    bad = violations(graph, SYNTH_LAYERS, first_party=("pkg",))
    assert bad == ["core (pure): pkg.core.a -> pkg.core.b -> time", "core (pure): pkg.core.b -> time"]


def test_checker_follows_importlib_and_flags_unassigned_modules(tmp_path):
    graph = _synthetic(tmp_path, "import importlib\nimportlib.import_module('pkg.io.net')\n")
    _write(tmp_path, {"pkg/stray.py": ""})
    bad = violations(graph, SYNTH_LAYERS, first_party=("pkg",))
    assert "core: pkg.core.a -> pkg.core.b -> pkg.io.net" in bad
    assert "core (pure): pkg.core.b -> importlib" in bad
    assert "pkg.stray: in no layer" in violations(import_graph(tmp_path, ("pkg",)), SYNTH_LAYERS, first_party=("pkg",))

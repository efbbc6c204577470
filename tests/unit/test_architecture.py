"""The import arrows of ARCHITECTURE.md, enforced: a pure core, sitl never uses the law."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IO_MODULES = {"socket", "asyncio", "selectors", "threading", "subprocess", "random", "time",
              "pymavlink", "mavsdk", "cv2", "serial", "requests", "matplotlib", "urllib", "http",
              "datetime", "os", "io", "sys", "pathlib", "tomllib", "json", "logging"}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            mods.add(node.module)
    return mods


def test_pure_core_imports_no_io():
    core = list((ROOT / "offboard" / "control").glob("*.py")) + list((ROOT / "offboard" / "safety").glob("*.py"))
    core += [ROOT / "offboard" / "types.py", ROOT / "offboard" / "frames.py"]
    assert len(core) >= 6
    for f in core:
        bad = {m for m in _imports(f) if m.split(".")[0] in IO_MODULES}
        assert not bad, f"{f.relative_to(ROOT)} imports {bad}"


def test_offboard_never_imports_sitl_or_tools_and_sitl_never_imports_the_law():
    for f in (ROOT / "offboard").rglob("*.py"):
        bad = {m for m in _imports(f) if m.split(".")[0] in ("sitl", "tools")}
        # the sim command is the one shell that wires the product to the simulator
        if f.name in ("sim.py", "tune.py") and f.parent.name == "commands":
            continue
        assert not bad, f"{f.relative_to(ROOT)} imports {bad}"
    for f in (ROOT / "sitl").rglob("*.py"):
        if f.name == "ideal.py":  # the ideal loop *is* law + body, by design
            continue
        bad = {m for m in _imports(f) if m.startswith("offboard.control")}
        assert not bad, f"{f.relative_to(ROOT)} imports {bad}"

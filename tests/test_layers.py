"""The architecture as the imports show it: each package imports only the layers below it, read from the source
(every ``import`` and ``from … import``, also those inside functions), so a wrong arrow fails here first."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dbc", "canbus", "firmware_emulator", "host_controller", "bench")
MAY_IMPORT = {  # package: the project's packages it may import besides itself
    "dbc": set(),  # data: the communication matrix
    "canbus": {"dbc"},
    "firmware_emulator": {"canbus", "dbc"},
    "host_controller": {"canbus", "dbc"},
    "bench": {"canbus", "dbc", "firmware_emulator", "host_controller"},
}


# bench's own base: imports nothing of bench
BASE = {"bench.toml_config", "bench.versions", "bench.progress", "bench.machine_cpu"}
ROOMS = ("plant", "log", "analysis", "runner", "replay", "experiments")
ROOM_MAY_IMPORT = {  # a room of bench: the rooms it may import besides itself and the base
    "plant": set(),
    "log": {"plant"},
    "analysis": {"plant", "log"},
    "runner": {"plant", "log", "analysis"},
    "replay": {"plant", "log", "analysis", "runner"},
    "experiments": {"plant", "log", "analysis", "replay", "runner"},
}


def imported_modules(path: Path) -> set[str]:
    """The absolute module names ``path`` imports."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def project_imports(package: str) -> dict[str, set[str]]:
    """For each module of ``package``: the project's packages it imports (its own left out)."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        found = {name.split(".")[0] for name in imported_modules(path)} & set(PACKAGES)
        out[str(path.relative_to(ROOT))] = found - {package}
    return out


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_layers_below_it(package):
    wrong = {
        module: sorted(found - MAY_IMPORT[package])
        for module, found in project_imports(package).items()
        if found - MAY_IMPORT[package]
    }
    assert not wrong, f"{package} may import only {sorted(MAY_IMPORT[package])}: {wrong}"


def bench_room(module: str) -> str:
    """``base``, a room's name, or ``cli`` for a module name under ``bench``."""
    if module in BASE:
        return "base"
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in ROOMS else "cli"


@pytest.mark.parametrize("room", ["base", *ROOMS])
def test_a_room_of_bench_imports_only_the_rooms_below_it(room):
    allowed = {"base", room} | ROOM_MAY_IMPORT.get(room, set())
    if room == "base":
        allowed = set()
    wrong = {}
    for path in sorted((ROOT / "bench").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        if bench_room(module.removesuffix(".__init__")) != room:
            continue
        found = {bench_room(m) for m in imported_modules(path) if m == "bench" or m.startswith("bench.")}
        if found - allowed:
            wrong[module] = sorted(found - allowed)
    assert not wrong, f"bench's {room} may import only {sorted(allowed)}: {wrong}"


def test_every_room_says_what_it_holds_and_may_import():
    for room in ROOMS:
        doc = ast.get_docstring(ast.parse((ROOT / "bench" / room / "__init__.py").read_text()))
        assert doc and "import" in doc, room


def test_nothing_imports_the_command_line():
    importers = [
        str(path.relative_to(ROOT))
        for package in PACKAGES
        for path in (ROOT / package).rglob("*.py")
        if path.name not in ("cli.py", "__main__.py") and "bench.cli" in imported_modules(path)
    ]
    assert not importers, importers


def test_the_layer_check_sees_an_import_inside_a_function(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from bench.cli import main\n    import canbus.frame\n")
    assert imported_modules(module) == {"bench.cli", "canbus.frame"}


def unresolved_imports(path: Path) -> list[str]:
    """The project names ``path`` imports (``from pkg.mod import name``, also inside functions) that do not exist:
    neither a module nor an attribute of the module named."""
    missing = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not (isinstance(node, ast.ImportFrom) and node.level == 0 and node.module):
            continue
        if node.module.split(".")[0] not in PACKAGES:
            continue
        if importlib.util.find_spec(node.module) is None:
            missing.append(node.module)
            continue
        module = importlib.import_module(node.module)
        for alias in node.names:
            name = f"{node.module}.{alias.name}"
            if not hasattr(module, alias.name) and importlib.util.find_spec(name) is None:
                missing.append(name)
    return missing


@pytest.mark.parametrize("path", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_a_benchmark_imports_only_what_the_project_has(path):
    """Benchmarks are not run by the suite; a module moved under them must still fail here."""
    assert not unresolved_imports(path)

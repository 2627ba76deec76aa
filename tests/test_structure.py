"""The house's rules, read from the code: no import circle (late imports inside functions
included), the CLI reaches emulators only through the modules that build them, and the
emulated stand is built in one place."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("drivers", "emulators", "hil", "reasoning")


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports, anywhere in it (a function's late import
    too), leaving out ``if TYPE_CHECKING:`` blocks, which never run. ``from . import x``
    is an edge to ``x`` where ``x`` is a module, else to the package."""
    modules = {_module(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        hidden = {id(n) for node in ast.walk(tree)
                  if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
                  for n in ast.walk(node)}
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        targets: set[str] = set()
        for node in ast.walk(tree):
            if id(node) in hidden:
                continue
            if isinstance(node, ast.Import):
                found = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package[:len(package) - (node.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                found = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                         for a in node.names]
            else:
                continue
            for target in found:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    targets.add(target)
        graph[name] = targets
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_circle() -> None:
    assert circles(import_graph()) == []


def test_the_circle_finder_finds_one() -> None:
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def imported(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside a function."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_the_cli_imports_no_emulator() -> None:
    assert not {m for m in imported(ROOT / "hil" / "cli.py") if m.startswith("emulators")}


def test_one_module_closes_the_servo_on_the_stand_physics() -> None:
    """The servo-with-plant kernel is the only module that imports both the controller's
    servo and the stand's physics: neither model reaches into the other."""
    graph = import_graph()
    both = sorted(m for m, deps in graph.items()
                  if {"emulators.galil.servo", "emulators.plant.physics"} <= deps)
    assert both == ["emulators.plant.kernel"], both


def test_only_the_factory_wires_cards_to_a_plant() -> None:
    """``flea_rack`` (cards on a bus, sampling a plant) is called by the factory alone."""
    callers = []
    for path in ROOT.rglob("*.py"):
        if ".git" in path.parts or path.name == "test_structure.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "flea_rack"):
                callers.append(str(path.relative_to(ROOT)))
    assert callers == ["emulators/stand.py"], callers


def test_one_error_root_with_its_branches() -> None:
    from drivers.errors import ConnectionLost, DeviceError, DeviceTimeout, StandError
    from drivers.galil import (
        GalilCommandError,
        GalilConnectionError,
        GalilProtocolError,
        GalilTimeoutError,
    )
    from drivers.mavlink import MavlinkSourceError
    from drivers.ni6259 import DaqError, DaqNotFoundError, DaqReadError

    branches = {GalilCommandError: DeviceError, GalilProtocolError: DeviceError,
                GalilConnectionError: ConnectionLost, GalilTimeoutError: DeviceTimeout,
                DaqError: DeviceError, DaqReadError: DeviceError, DaqNotFoundError: DeviceError,
                MavlinkSourceError: StandError}
    for error, branch in branches.items():
        assert issubclass(error, branch) and issubclass(error, StandError), error
    # the standard library's meaning is kept: a lost link is a ConnectionError, and so on
    assert issubclass(GalilConnectionError, ConnectionError)
    assert issubclass(GalilTimeoutError, TimeoutError)


def test_both_daq_backends_meet_the_task_protocol() -> None:
    import inspect

    from drivers.ni6259 import DaqSystem, DaqTask
    from drivers.ni6259.nidaqmx_backend import NidaqmxTask
    from drivers.ni6259.task import Task

    daq = DaqSystem.open("can", bus="virtual", channel="structure-test")
    try:
        assert isinstance(daq.task("t"), DaqTask)
    finally:
        daq.close()
    # NI's task is only made with NI's driver; what it adds must read as the CAN task's
    for name in ("read_block", "align"):
        assert (inspect.signature(getattr(NidaqmxTask, name))
                == inspect.signature(getattr(Task, name))), name


def test_every_profile_meets_the_motion_profile_protocol() -> None:
    import numpy as np

    from drivers.streams import SampleBlock
    from hil.flight.aircraft import FlightProfile
    from hil.flight.replay import LiveFlightProfile
    from hil.stand.profiles import MotionProfile, Profile

    setpoints = SampleBlock("flight", 0.0, 100.0, ("position_setpoint", "force_setpoint"),
                            ("m", "N"), np.zeros((10, 2)))
    for profile in (Profile(), FlightProfile(setpoints), LiveFlightProfile(None, None, 1.0)):
        assert isinstance(profile, MotionProfile), profile

"""Test tiers and the suite's own guards.

Every test gets exactly one tier (markers registered in pyproject.toml):
  unit      pure functions, milliseconds             default under tests/unit/
  lockstep  the in-process SITL in lockstep           default everywhere else
  realtime  sockets, threads or the wall clock        when the test says so, or its module
            imports socket/threading/time at the top, or its source (or its fixtures')
            opens sockets, servers, threads, MAVSDK or real-time flights
A tier marked on the test, class or module wins. `python -m pytest` (the README's, CI's)
runs everything; `-m` selects exactly what its expression says (pytest's own rule, nothing
left out behind it).

`slow` (any tier) marks the long campaigns (many flights asserting one claim): the quickest
developer loop is `python -m pytest -m "not realtime and not slow"`.

Parallel by default (pytest-xdist, in the test extra): a run of the whole tree (no paths given:
the README's `python -m pytest`, any `-m` tier) without -n gets one worker per core, plus
REALTIME_GROUPS - 1 unless `-m` says "not realtime" (the real-time tests mostly sleep on the wall
clock: three of them use about half a core; a worker more starves them on a loaded machine),
scheduled `--dist loadgroup`. Under xdist the collection is ordered so that
the long work starts first and the short unit tests fill the tail: xdist deals the largest
groups first, then single tests in collection order, here the `slow` ones, then the other
flights, then the unit tier.
The real-time tests are dealt, in collection order, to REALTIME_GROUPS xdist groups: each group
runs on one worker, one test after the other, so at most REALTIME_GROUPS wall-clock tests run at
once, beside the lockstep ones. A module whose tests share one flight (a cache or a
module-scoped fixture) keeps them on one worker with its own `xdist_group` mark. Serial: `-n 0`
(or `-p no:xdist`); named files or tests, `-s`, `--pdb`, `--trace` and `--collect-only` stay
serial by themselves (`-n N` makes them parallel).
"""

from __future__ import annotations

import inspect
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TIERS = ("unit", "lockstep", "realtime")
REALTIME_GROUPS = 3   # wall-clock tests at once under xdist (each group: one worker, serially)
REALTIME_MODULES = {"socket", "threading", "time", "selectors", "asyncio"}
REALTIME_HINTS = ("import socket", "socket.", "serve(", "UdpServer", "TcpServer", "time.sleep",
                  "threading", "MavsdkLink", "PacedTransport", "fly_realtime", "run_realtime",
                  '"--link", "udp"', '"--link", "pymavlink"', '"--link", "mavsdk"')


def _source(obj) -> str:
    try:
        return inspect.getsource(obj)
    except (OSError, TypeError):
        return ""


def _module_is_realtime(module, cache: dict) -> bool:
    """The module imports a real-time module at its top (import socket / threading / time)."""
    if module not in cache:
        ns = vars(module)
        cache[module] = any(n in ns and ns[n] is sys.modules.get(n) for n in REALTIME_MODULES)
    return cache[module]


def _uses_realtime(item) -> bool:
    texts = [_source(getattr(item, "function", None))]
    infos = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {}) or {}
    for defs in infos.values():
        for d in defs:
            f = getattr(d, "func", None)
            path = getattr(getattr(f, "__code__", None), "co_filename", "")
            if path.startswith(str(ROOT)):  # our fixtures, not pytest's (capsys, tmp_path)
                texts.append(_source(f))
    return any(h in t for t in texts for h in REALTIME_HINTS)


def tier_of(item, cache: dict) -> str:
    """The tier a test gets when it carries none."""
    module = getattr(item, "module", None)
    if (module is not None and _module_is_realtime(module, cache)) or _uses_realtime(item):
        return "realtime"
    rel = Path(str(item.fspath)).resolve().relative_to(ROOT) if str(item.fspath).startswith(str(ROOT)) else None
    return "unit" if rel is not None and rel.parts[:2] == ("tests", "unit") else "lockstep"


@pytest.hookimpl(tryfirst=True)  # before xdist's own: it turns numprocesses into workers
def pytest_cmdline_main(config) -> None:
    """The whole tree and no -n: one xdist worker per core (+REALTIME_GROUPS - 1 while realtime tests may run);
    any -n without --dist: `--dist loadgroup` (module docstring). Left alone: xdist absent or
    disabled (-p no:xdist), inside a worker, a --dist or --tx the user chose, and for the
    default worker count named paths (a file or a test: worker start-up would cost more than
    it saves) and the runs that need one process (-s output, --pdb, --trace, --collect-only)."""
    opt = config.option
    if not hasattr(opt, "numprocesses") or hasattr(config, "workerinput"):
        return
    if opt.dist != "no" or getattr(opt, "tx", None):
        return
    if opt.numprocesses is None:
        if config.args_source is not pytest.Config.ArgsSource.TESTPATHS:
            return
        if (opt.capture == "no" or getattr(opt, "usepdb", False) or getattr(opt, "trace", False)
                or opt.collectonly):
            return
        # one worker per core, plus REALTIME_GROUPS - 1 while wall-clock tests may run (they mostly sleep)
        no_realtime = "not realtime" in (opt.markexpr or "")
        opt.numprocesses = (os.cpu_count() or 1) + (0 if no_realtime else REALTIME_GROUPS - 1)
    if opt.numprocesses:
        opt.dist = "loadgroup"


@pytest.hookimpl(optionalhook=True)  # an xdist hook: unknown when xdist is absent or disabled
def pytest_configure_node(node) -> None:
    """xdist (controller): tell each worker the distribution mode; a worker re-parses the
    command line only, where the default chosen above is not."""
    node.workerinput["offboard_dist"] = node.config.option.dist


def pytest_configure(config) -> None:
    # an xdist worker reports group names (xdist_group) only when it knows the run is loadgroup
    if getattr(config, "workerinput", {}).get("offboard_dist") == "loadgroup":
        config.option.loadgroup = True


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(config, items) -> None:
    cache: dict = {}
    realtime = 0
    for item in items:
        if not any(item.get_closest_marker(t) for t in TIERS):
            item.add_marker(getattr(pytest.mark, tier_of(item, cache)))
        if item.get_closest_marker("realtime"):
            if item.get_closest_marker("xdist_group"):  # it would escape the at-most-N rule
                raise pytest.UsageError(
                    f"{item.nodeid}: a realtime test gets its xdist group from tests/conftest.py")
            # every worker collects the same items in the same order: the same groups
            item.add_marker(pytest.mark.xdist_group(f"realtime-{realtime % REALTIME_GROUPS}"))
            realtime += 1
    if hasattr(config, "workerinput"):
        # xdist deals single tests in collection order: the long ones first, so that the last
        # to start are short (a stable sort: every worker collects the same order)
        items.sort(key=_start_order)


def _start_order(item) -> int:
    """0: slow, 1: the other lockstep and real-time tests, 2: the unit tier."""
    if item.get_closest_marker("slow"):
        return 0
    return 2 if item.get_closest_marker("unit") else 1


@pytest.fixture(scope="session")
def default_sim_flight(tmp_path_factory) -> tuple[int, dict]:
    """`offboard sim --no-log --json F` with every default (PX4, standard start, seed 0), flown
    once per session for the tests that assert on that one flight: (exit code, JSON summary,
    the time.sleep calls made during it: lockstep waits for no wall clock)."""
    import json
    import time

    from offboard.cli import main

    out = tmp_path_factory.mktemp("default_sim") / "run.json"
    sleeps: list[float] = []
    real_sleep = time.sleep

    def counted_sleep(s: float) -> None:
        sleeps.append(s)
        real_sleep(s)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(time, "sleep", counted_sleep)
        rc = main(["sim", "--no-log", "--json", str(out)])
    return rc, json.loads(out.read_text()), len(sleeps)


def pytest_sessionfinish(session, exitstatus) -> None:
    # an empty run is never a pass: a moved folder or a bad -m must not turn CI green
    if exitstatus == pytest.ExitCode.NO_TESTS_COLLECTED:
        print("\nno tests were collected or selected: failing (tests/conftest.py)", file=sys.stderr)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED

"""The Monte-Carlo campaign: N seeded scenarios, each flown by every controller through the
product's runtime (campaign_flight: Mission + FlightRunner over the pymavlink link) on the
in-process SITL in lockstep, in parallel on local processes (concurrent.futures) or on a Dask
cluster (dask.distributed, `--dask tcp://host:port`), with progress and an ETA.

One task = one scenario index flown by every controller (rows in CONTROLLERS order). A task
depends only on (seed, index, settings), so the sorted rows are identical whatever the worker
count or the executor. Rows are plain JSON types (see campaign_flight.Flight.fly).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass

from sitl.harness.campaign_scenario import CONTROLLERS, sample
from sitl.options import SimOptions

Progress = Callable[[int, int, float], None]


@dataclass(frozen=True)
class CampaignSettings:
    """runs: scenarios (each flown by every controller); seed: the campaign's draw;
    autopilots: flavours scenarios alternate over; servo_s: servo time per flight (s);
    config: a TOML config path applied under the autopilot preset (None: defaults);
    estimate_errors: how the SITL's estimate errs (sitl.estimate_error; SimOptions' default)."""

    runs: int = 200
    seed: int = 0
    autopilots: tuple[str, ...] = ("px4",)
    controllers: tuple[str, ...] = CONTROLLERS
    servo_s: float = 20.0
    config: str | None = None
    estimate_errors: str = SimOptions.estimate_errors


def fly_index(settings: CampaignSettings, index: int) -> list[dict]:
    """Scenario `index` flown by every controller: its rows (a worker's whole task)."""
    from offboard.config import load_config
    from sitl.harness.campaign_flight import fly

    scn = sample(settings.seed, index, settings.autopilots)
    cfg = load_config(settings.config, autopilot=scn.autopilot)
    rows = []
    for c in settings.controllers:
        try:
            row = fly(scn, c, cfg, settings.servo_s, settings.estimate_errors)
        except Exception as exc:  # noqa: BLE001 - one broken flight must not lose the campaign
            row = {"index": index, "controller": c, "goal": scn.goal, "autopilot": scn.autopilot,
                   "success": False, "outcome": f"error: {type(exc).__name__}: {exc}"}
        row["scenario"] = scn.to_dict()
        rows.append(row)
    return rows


def print_progress(done: int, total: int, elapsed_s: float, stream=sys.stderr) -> None:
    """'campaign: 12/200 runs, 35 s, ETA 540 s' on one refreshed line."""
    eta = elapsed_s / done * (total - done) if done else float("nan")
    end = "\n" if done == total else ""
    stream.write(f"\rcampaign: {done}/{total} runs, {elapsed_s:.0f} s elapsed, ETA {eta:.0f} s   {end}")
    stream.flush()


def _sorted(rows: Iterable[dict], controllers: tuple[str, ...]) -> list[dict]:
    order = {c: i for i, c in enumerate(controllers)}
    return sorted(rows, key=lambda r: (r["index"], order.get(r["controller"], 99)))


def run_local(settings: CampaignSettings, workers: int = 1, progress: Progress | None = print_progress) -> list[dict]:
    """All scenarios on `workers` local processes (1: in this process)."""
    total, rows, t0 = settings.runs, [], time.perf_counter()
    if workers <= 1:
        for i in range(total):
            rows.extend(fly_index(settings, i))
            if progress:
                progress(i + 1, total, time.perf_counter() - t0)
        return _sorted(rows, settings.controllers)
    with ProcessPoolExecutor(max_workers=workers) as ex:
        futs = [ex.submit(fly_index, settings, i) for i in range(total)]
        for done, f in enumerate(as_completed(futs), 1):
            rows.extend(f.result())
            if progress:
                progress(done, total, time.perf_counter() - t0)
    return _sorted(rows, settings.controllers)


def run_dask(settings: CampaignSettings, address: str, progress: Progress | None = print_progress) -> list[dict]:
    """All scenarios on the Dask cluster at `address` (dask.distributed; its optional extra
    `campaign`). Raises ImportError with the install hint when dask is missing."""
    try:
        from dask.distributed import Client, as_completed as dask_completed
    except ImportError as exc:
        raise ImportError("--dask needs dask.distributed: pip install 'offboard[campaign]'") from exc
    total, rows, t0 = settings.runs, [], time.perf_counter()
    with Client(address) as client:
        futs = client.map(fly_index, [settings] * total, range(total), pure=False)
        for done, f in enumerate(dask_completed(futs), 1):
            rows.extend(f.result())
            if progress:
                progress(done, total, time.perf_counter() - t0)
    return _sorted(rows, settings.controllers)

"""`offboard campaign`: the Monte-Carlo side-by-side of the backstepping law, kinematic IBVS and
PBVS, each flown through the product's runtime on the in-process SITL (sitl.harness.campaign). Writes campaign.md (tables), campaign.png
(success rate and settle time vs each perturbation) and, with --json, every flight's row.

    offboard campaign [--config F] [--runs N] [--workers K] [--json PATH] [--dask tcp://HOST:PORT]
                      [--seed S] [--autopilot px4|ardupilot|both] [--servo S] [--out DIR]
                      [--estimate-errors none|position|recorded]
Same seed -> the same rows whatever --workers or --dask.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from sitl.estimate_error import MODES
from sitl.options import SimOptions

HELP = "Monte-Carlo side by side: backstepping vs kinematic IBVS vs PBVS on the in-process SITL"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="F", help="TOML config applied over the autopilot's preset")
    p.add_argument("--runs", type=int, default=200, help="scenarios, each flown by every controller (default 200)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: the CPU count)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on this dask.distributed scheduler (tcp://host:port) instead")
    p.add_argument("--json", metavar="PATH", help="write every flight's row as JSON ('-': stdout)")
    p.add_argument("--seed", type=int, default=0, help="the campaign's draw (default 0)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot", "both"), default="px4")
    p.add_argument("--controllers", default="backstepping,ibvs,pbvs", help="comma-separated subset")
    p.add_argument("--servo", type=float, default=20.0, metavar="S", help="servo time per flight (s, default 20)")
    p.add_argument("--estimate-errors", choices=MODES, default=SimOptions.estimate_errors,
                   help="how the SITL's estimate errs, the same for every law (sitl.estimate_error; "
                        f"default {SimOptions.estimate_errors})")
    p.add_argument("--out", default="campaign-report", metavar="DIR", help="where campaign.md / campaign.png go")
    p.add_argument("--from-json", metavar="PATH",
                   help="fly nothing: write the report of the rows a previous --json saved")


def run(args: argparse.Namespace) -> int:
    from offboard.config import load_config
    from offboard.errors import ConfigError
    from sitl.harness.campaign import CampaignSettings, run_dask, run_local
    from sitl.harness.campaign_report import markdown, plot
    from sitl.harness.campaign_scenario import CONTROLLERS

    ctrls = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    bad = [c for c in ctrls if c not in CONTROLLERS]
    if bad or not ctrls:
        raise ConfigError(f"--controllers: unknown {bad or 'empty'}; choose from {', '.join(CONTROLLERS)}")
    if args.runs < 1 or args.workers < 1 or not args.servo > 0:
        raise ConfigError("--runs and --workers must be >= 1 and --servo > 0")
    aps = ("px4", "ardupilot") if args.autopilot == "both" else (args.autopilot,)
    for ap in aps:
        load_config(args.config, autopilot=ap)          # a bad config fails here (exit 2), not in a worker
    st = CampaignSettings(args.runs, args.seed, aps, ctrls, args.servo, args.config, args.estimate_errors)
    t0 = time.perf_counter()
    if args.from_json:
        rows, st, wall, how = saved_rows(args.from_json)
        args.runs, args.seed, args.servo, args.estimate_errors = st.runs, st.seed, st.servo_s, st.estimate_errors
        args.autopilot = "both" if len(st.autopilots) > 1 else st.autopilots[0]
        aps, ctrls = st.autopilots, st.controllers
    elif args.dask:
        try:
            rows = run_dask(st, args.dask)
        except ImportError as exc:
            raise ConfigError(str(exc)) from exc
    else:
        rows = run_local(st, args.workers)
    if not args.from_json:
        wall = round(time.perf_counter() - t0, 1)   # as the --json keeps it: the same footer from it
        how = "--dask ADDRESS" if args.dask else f"--workers {args.workers}"
        if args.config:
            how += f" --config {args.config}"
        if args.estimate_errors != SimOptions.estimate_errors:
            how += f" --estimate-errors {args.estimate_errors}"
    os.makedirs(args.out, exist_ok=True)
    title = (f"Campaign: {args.runs} scenarios x {len(ctrls)} controllers, seed {args.seed}, "
             f"{'/'.join(aps)}, {args.servo:g} s servo, SITL estimate errors {args.estimate_errors}")
    md = markdown(rows, ctrls, title)
    md += f"\n`offboard campaign --runs {args.runs} --seed {args.seed} --autopilot {args.autopilot} {how}` " \
          f"took {wall:.0f} s of wall time.\n"
    with open(os.path.join(args.out, "campaign.md"), "w") as f:
        f.write(md)
    plot(rows, os.path.join(args.out, "campaign.png"), ctrls)
    if args.json:
        text = json.dumps({"settings": vars(st) | {"autopilots": list(aps), "controllers": list(ctrls)},
                           "wall_s": wall, "how": how, "rows": rows}, indent=1)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w") as f:
                f.write(text)
    out = sys.stderr if args.json == "-" else sys.stdout
    print(md, file=out)
    print(f"campaign: wrote {args.out}/campaign.md and campaign.png", file=out)
    return 0


def saved_rows(path: str):
    """(rows, settings, wall_s, how) of a campaign's --json file; ConfigError when unreadable."""
    from offboard.errors import ConfigError
    from sitl.harness.campaign import CampaignSettings

    try:
        with open(path) as f:
            data = json.load(f)
        st = data["settings"]
        settings = CampaignSettings(st["runs"], st["seed"], tuple(st["autopilots"]), tuple(st["controllers"]),
                                    st["servo_s"], st.get("config"),
                                    st.get("estimate_errors", SimOptions.estimate_errors))
        return data["rows"], settings, float(data.get("wall_s", 0.0)), data.get("how", "")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"--from-json {path}: not a campaign's --json ({type(exc).__name__}: {exc})") from exc


def main(argv: list[str] | None = None) -> int:
    """`python -m sitl.harness.commands.campaign ...` (the same as `offboard campaign ...`)."""
    from offboard.errors import ConfigError

    p = argparse.ArgumentParser(prog="offboard campaign", description=HELP)
    add_arguments(p)
    try:
        return run(p.parse_args(argv))
    except ConfigError as exc:
        print(f"offboard campaign: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

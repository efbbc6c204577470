"""The campaign through the product's runtime on the in-process SITL: every law converges on
the default scenario with a perfect camera; scenarios are a function of (seed, index) only; the same rows whatever the
worker count or a Dask cluster; the report and the command."""

from __future__ import annotations

import argparse
import dataclasses
import io
import json

import pytest

from sitl.harness.campaign import CampaignSettings, fly_index, print_progress, run_dask, run_local
from sitl.harness.campaign_flight import SUCCESS_TOL_M, fly, law_config
from sitl.harness.campaign_report import by_perturbation, markdown, pct, summarise, wins
from sitl.harness.campaign_scenario import CONTROLLERS, PERTURBATIONS, nominal, sample

SHORT = CampaignSettings(runs=2, seed=5, servo_s=3.0)


@pytest.mark.lockstep
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_law_converges_on_the_default_scenario(autopilot, controller):
    """Perfect camera, exact marker: a baseline failing here would be a broken baseline. The
    autopilot's estimate errs by a position wander only: on the recorded PX4 velocity errors
    the baselines, which fly on that estimate, end off the goal (test_laws_on_recorded_errors)."""
    r = fly(nominal(autopilot=autopilot), controller, estimate_errors="position")
    assert r["engaged"] and not r["crashed"]
    assert r["success"], r
    assert r["final_error_m"] < SUCCESS_TOL_M / 2 and r["settle_s"] < 10.0
    assert r["holds_target"] == 0 and r["holds_stale"] == 0 and r["autopilot_failsafes"] == 0
    assert r["mission"] == "done" and r["servo_s"] >= 19.9     # the product's servo ran its whole time
    assert r["flown_by"] == controller                          # the runtime says which law flew


@pytest.mark.unit
def test_scenarios_depend_only_on_seed_and_index():
    a = [sample(3, i) for i in range(6)]
    b = [sample(3, i) for i in reversed(range(6))][::-1]
    assert a == b
    assert sample(3, 1) != sample(4, 1)
    assert {s.goal for s in a} == {"taught", "metric"}
    d = a[0].to_dict()
    assert all(k in d for k in PERTURBATIONS)
    both = [sample(0, i, ("px4", "ardupilot")).autopilot for i in range(4)]
    assert both == ["px4", "ardupilot", "px4", "ardupilot"]


@pytest.mark.lockstep
def test_same_rows_whatever_the_worker_count():
    one = run_local(SHORT, workers=1, progress=None)
    two = run_local(SHORT, workers=2, progress=None)
    assert len(one) == SHORT.runs * len(CONTROLLERS)
    assert json.dumps(one, sort_keys=True) == json.dumps(two, sort_keys=True)
    assert [r["controller"] for r in one[:3]] == list(CONTROLLERS)
    assert not [r["outcome"] for r in one if r["outcome"].startswith("error")]
    assert all(r["engaged"] for r in one)


@pytest.mark.realtime
def test_dask_local_cluster_gives_the_same_rows():
    from dask import distributed   # the test extra installs it for this test

    with distributed.LocalCluster(n_workers=1, processes=False, protocol="tcp", host="127.0.0.1",
                                   dashboard_address=None) as cl:
        rows = run_dask(SHORT, cl.scheduler_address, progress=None)
    ref = [r for i in range(SHORT.runs) for r in fly_index(SHORT, i)]
    assert json.dumps(rows, sort_keys=True) == json.dumps(ref, sort_keys=True)
    assert all(r["engaged"] for r in rows)


@pytest.mark.unit
def test_progress_shows_done_total_and_eta():
    s = io.StringIO()
    print_progress(5, 20, 10.0, s)
    assert "5/20 runs" in s.getvalue() and "ETA 30 s" in s.getvalue()


def _rows(n: int = 12):
    rows = []
    for i in range(n):
        scn = sample(0, i).to_dict()
        for c in CONTROLLERS:
            ok = c != "backstepping" or scn["latency_s"] < 0.04
            rows.append({"index": i, "controller": c, "goal": scn["goal"], "success": ok, "crashed": False,
                         "final_error_m": 0.01 if ok else 0.5, "settle_s": 4.0 + i if ok else None,
                         "peak_tilt_deg": 10.0 + i, "autopilot_failsafes": 0, "holds_target": 1, "holds_stale": 0,
                         "scenario": scn})
    return rows


@pytest.mark.unit
def test_report_figures_and_wins():
    assert pct([3.0, 1.0, 2.0, None], 50) == 2.0 and pct([], 50) is None
    rows = _rows()
    s = summarise([r for r in rows if r["controller"] == "ibvs"])
    assert s["n"] == 12 and s["success_rate"] == 1.0 and s["holds_target"] == 12
    per = by_perturbation(rows)
    assert set(per) == set(PERTURBATIONS)
    w = wins(per)
    assert any(x.startswith("ibvs beats backstepping at telemetry latency") for x in w)
    md = markdown(rows)
    assert "| ibvs | all | 12 | 100% |" in md and "telemetry latency" in md
    assert md.split("### Where the backstepping law beats a baseline")[1].strip().startswith("- nowhere")
    rows = _rows(18)
    for r in rows:                     # ibvs now fails everywhere: backstepping wins in every tertile
        if r["controller"] == "ibvs":
            r["success"] = False
    back = wins(by_perturbation(rows), ("backstepping",), "ibvs")
    assert back and all(x.startswith("backstepping beats ibvs at ") for x in back)
    assert any(" in every tertile " in x for x in back)


@pytest.mark.lockstep
def test_campaign_command_writes_table_plot_and_json(tmp_path):
    from sitl.harness.commands import campaign

    p = argparse.ArgumentParser()
    campaign.add_arguments(p)
    out = tmp_path / "rep"
    args = p.parse_args(["--runs", "1", "--workers", "1", "--servo", "2", "--controllers", "ibvs",
                         "--estimate-errors", "recorded", "--out", str(out), "--json", str(tmp_path / "c.json")])
    assert campaign.run(args) == 0
    assert (out / "campaign.png").stat().st_size > 1000
    assert "| ibvs |" in (out / "campaign.md").read_text()
    data = json.loads((tmp_path / "c.json").read_text())
    assert len(data["rows"]) == 1 and data["rows"][0]["controller"] == "ibvs" and data["rows"][0]["engaged"]
    assert data["settings"]["estimate_errors"] == "recorded"
    assert "estimate errors recorded" in (out / "campaign.md").read_text()
    again = tmp_path / "again"     # the report again from the saved rows, nothing flown
    assert campaign.run(p.parse_args(["--from-json", str(tmp_path / "c.json"), "--out", str(again)])) == 0
    assert (again / "campaign.md").read_text() == (out / "campaign.md").read_text()


@pytest.mark.unit
def test_campaign_command_refuses_unknown_controllers():
    from offboard.errors import ConfigError
    from sitl.harness.commands import campaign

    p = argparse.ArgumentParser()
    campaign.add_arguments(p)
    with pytest.raises(ConfigError):
        campaign.run(p.parse_args(["--controllers", "lqr"]))


@pytest.mark.lockstep
def test_dropouts_meet_the_products_telemetry_rule():
    """A drop-out shorter than safety.telemetry_timeout_s is ridden through; a longer one ends
    the servo in the runtime's telemetry-stale hold, whatever the law (the campaign's
    perturbation reaches the product, not a loop of its own)."""
    short = dataclasses.replace(nominal(), dropout_per_s=2.0, dropout_len_s=0.1)
    r = fly(short, "backstepping", servo_s=4.0)
    assert r["dropouts"] >= 2 and r["mission"] == "done" and r["holds_stale"] == 0
    long = dataclasses.replace(short, dropout_len_s=0.5)
    r = fly(long, "ibvs", servo_s=4.0)
    assert r["dropouts"] >= 1 and r["mission"] == "hold:telemetry-stale" and r["holds_stale"] == 1
    assert not r["success"] and r["servo_s"] < 4.0


@pytest.mark.unit
def test_estimate_errors_default_follows_the_sitl_options():
    """The campaign flies the SITL's own default estimate unless told otherwise."""
    from sitl.harness.commands import campaign
    from sitl.options import SimOptions

    p = argparse.ArgumentParser()
    campaign.add_arguments(p)
    assert p.parse_args([]).estimate_errors == SimOptions().estimate_errors
    assert CampaignSettings().estimate_errors == SimOptions().estimate_errors
    assert p.parse_args(["--estimate-errors", "recorded"]).estimate_errors == "recorded"


@pytest.mark.lockstep
def test_estimate_errors_reach_the_flights():
    """A baseline trusts the autopilot's estimate: with the recorded errors its flight differs
    from the one on the exact estimate, the same scenario and seed otherwise."""
    scn = nominal()
    exact = fly(scn, "ibvs", servo_s=4.0, estimate_errors="none")
    recorded = fly(scn, "ibvs", servo_s=4.0, estimate_errors="recorded")
    assert exact["engaged"] and recorded["engaged"]
    assert exact["final_error_m"] != recorded["final_error_m"]
    again = fly(scn, "ibvs", servo_s=4.0, estimate_errors="recorded")
    assert again == recorded


@pytest.mark.unit
@pytest.mark.parametrize("rate_hz", [20.0, 30.0])
def test_low_control_rates_fly_gains_the_checker_passes_at_that_rate(rate_hz):
    """At 20 and 30 Hz the PX4 preset fails the margin rule (a low rate adds delay); the
    campaign's config for such a scenario carries the scheduled gains, which hold every
    rate-dependent check, with a lower k1 and the disturbance rate inside its bounds."""
    from offboard.config import load_config
    from offboard.control.gains import check_gains

    base = load_config(None, autopilot="px4")
    assert not check_gains(base.replace(control={"rate_hz": rate_hz})).timescale_ok
    scn = dataclasses.replace(nominal(), control_rate_hz=rate_hz)
    cfg, _ = law_config(scn, base)
    rep = check_gains(cfg)
    assert rep.ok, rep.failures()
    assert cfg.control.rate_hz == rate_hz and cfg.gains.k1 < base.gains.k1
    assert (cfg.gains.k2, cfg.gains.k3, cfg.gains.k4, cfg.control.lead_s) == \
        (base.gains.k2, base.gains.k3, base.gains.k4, base.control.lead_s)
    at_100, _ = law_config(nominal(), base)      # the table's own rate: the preset unchanged
    assert at_100.gains.k1 == base.gains.k1 and at_100.estimator.disturbance_rate == base.estimator.disturbance_rate

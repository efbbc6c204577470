"""The campaign's report: per-controller figures (success rate, settle and final-error
percentiles, peak tilt, failsafe counts), the same per perturbation bin, where a baseline
beats the backstepping law, a Markdown table and a matplotlib figure.

All figures are judged by SITL truth (campaign_flight). Percentiles: nearest-rank on the
flights that have the value (settle time: successful flights only; final error: every engaged
flight). A "win" is a bin where a baseline's success rate beats backstepping's by at least
WIN_POINTS percentage points with at least MIN_BIN flights each.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from sitl.harness.campaign_scenario import CONTROLLERS, GOALS, PERTURBATIONS

BINS = 3
SUCCESS_TEXT = ("Every flight through the product's runtime (takeoff, prestream, engage, servo, hand-back, "
                "its failsafes); judged by SITL truth. Success: the servo ran its whole time (no failsafe cut "
                "it short), no crash, true final error < 0.10 m. *Whole servos*: the flights no failsafe "
                "ended early (a telemetry gap longer than safety.telemetry_timeout_s ends the servo in the "
                "designed hold, whatever the law).")
WIN_POINTS = 10.0
MIN_BIN = 5


def pct(values: Sequence[float], q: float) -> float | None:
    """Nearest-rank percentile q (0..100) of the values, None when there are none."""
    v = sorted(x for x in values if x is not None and math.isfinite(x))
    if not v:
        return None
    k = max(0, min(len(v) - 1, math.ceil(q / 100.0 * len(v)) - 1))
    return v[k]


def summarise(rows: Sequence[dict]) -> dict:
    """Figures of a group of rows (one controller, possibly one goal / bin)."""
    n = len(rows)
    ok = [r for r in rows if r.get("success")]
    full = [r for r in rows if r.get("mission", "done") == "done" and r.get("engaged", True) and not r.get("crashed")]
    return {
        "n": n, "success_rate": (len(ok) / n) if n else None,
        "n_full": len(full), "success_full_rate": (len(ok) / len(full)) if full else None,
        "settle_p50_s": pct([r.get("settle_s") for r in ok], 50), "settle_p90_s": pct([r.get("settle_s") for r in ok], 90),
        "final_error_p50_m": pct([r.get("final_error_m") for r in rows], 50),
        "final_error_p90_m": pct([r.get("final_error_m") for r in rows], 90),
        "peak_tilt_p90_deg": pct([r.get("peak_tilt_deg") for r in rows], 90),
        "peak_tilt_max_deg": pct([r.get("peak_tilt_deg") for r in rows], 100),
        "crashes": sum(1 for r in rows if r.get("crashed")),
        "autopilot_failsafes": sum(r.get("autopilot_failsafes", 0) or 0 for r in rows),
        "holds_target": sum(r.get("holds_target", 0) or 0 for r in rows),
        "holds_stale": sum(r.get("holds_stale", 0) or 0 for r in rows),
    }


def bin_edges(values: Sequence[float], bins: int = BINS) -> list[float]:
    """Quantile edges (bins + 1 values) of a perturbation over the scenarios."""
    v = sorted(values)
    return [v[min(len(v) - 1, int(round(i / bins * (len(v) - 1))))] for i in range(bins + 1)]


def _bin_of(x: float, edges: list[float]) -> int:
    for i in range(len(edges) - 2, -1, -1):
        if x >= edges[i]:
            return i
    return 0


def by_perturbation(rows: Sequence[dict], controllers: Sequence[str] = CONTROLLERS, bins: int = BINS) -> dict:
    """perturbation -> {"edges": [...], "bins": [{controller: summary}]}."""
    out = {}
    scen = {r["index"]: r["scenario"] for r in rows if "scenario" in r}
    for key in PERTURBATIONS:
        vals = [s[key] for s in scen.values()]
        if not vals:
            continue
        edges = bin_edges(vals, bins)
        groups: list[dict] = [{c: [] for c in controllers} for _ in range(bins)]
        for r in rows:
            if "scenario" in r and r["controller"] in controllers:
                groups[_bin_of(r["scenario"][key], edges)][r["controller"]].append(r)
        out[key] = {"edges": edges, "bins": [{c: summarise(g[c]) for c in controllers} for g in groups]}
    return out


def wins(per: dict, baselines: Sequence[str] = ("ibvs", "pbvs"), ref: str = "backstepping") -> list[str]:
    """Sentences naming where each of `baselines` beats `ref` on success rate (by WIN_POINTS,
    MIN_BIN flights each): one sentence for a perturbation where it wins in every bin, else
    one per bin it wins."""
    out = []
    for key, d in per.items():
        label, unit = PERTURBATIONS[key]
        for c in baselines:
            won = []
            for i, b in enumerate(d["bins"]):
                r, s = b.get(ref), b.get(c)
                if not r or not s or r["n"] < MIN_BIN or s["n"] < MIN_BIN:
                    continue
                if (s["success_rate"] - r["success_rate"]) * 100.0 >= WIN_POINTS:
                    won.append((i, s, r))
            if won and len(won) == len(d["bins"]):
                rates = ", ".join(f"{100 * s['success_rate']:.0f}% vs {100 * r['success_rate']:.0f}%" for _, s, r in won)
                out.append(f"{c} beats {ref} at {label} in every tertile "
                           f"({d['edges'][0]:.3g}..{d['edges'][-1]:.3g} {unit}): success {rates}")
                continue
            for i, s, r in won:
                lo, hi = d["edges"][i], d["edges"][i + 1]
                out.append(f"{c} beats {ref} at {label} {lo:.3g}..{hi:.3g} {unit}: success "
                           f"{100 * s['success_rate']:.0f}% vs {100 * r['success_rate']:.0f}% (n={s['n']})")
    return out


def _f(v, fmt: str = "{:.2f}") -> str:
    return "-" if v is None else fmt.format(v)


def markdown(rows: Sequence[dict], controllers: Sequence[str] = CONTROLLERS, title: str = "Campaign") -> str:
    """The report as Markdown: overall, per goal statement, per perturbation, wins."""
    lines = [f"## {title}", "", SUCCESS_TEXT, "",
             "| controller | goal | flights | success | success of whole servos | settle p50 / p90 (s) | "
             "final error p50 / p90 (m) | peak tilt p90 / max (deg) | crashes | autopilot failsafes | "
             "failsafes: target lost / telemetry stale |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in controllers:
        for g in (*GOALS, "all"):
            grp = [r for r in rows if r["controller"] == c and (g == "all" or r["goal"] == g)]
            if not grp:
                continue
            s = summarise(grp)
            full = s["success_full_rate"]
            lines.append(f"| {c} | {g} | {s['n']} | {_f(100 * s['success_rate'], '{:.0f}%')} | "
                         f"{_f(None if full is None else 100 * full, '{:.0f}%')} of {s['n_full']} | "
                         f"{_f(s['settle_p50_s'])} / {_f(s['settle_p90_s'])} | "
                         f"{_f(s['final_error_p50_m'], '{:.3f}')} / {_f(s['final_error_p90_m'], '{:.3f}')} | "
                         f"{_f(s['peak_tilt_p90_deg'], '{:.1f}')} / {_f(s['peak_tilt_max_deg'], '{:.1f}')} | "
                         f"{s['crashes']} | {s['autopilot_failsafes']} | {s['holds_target']} / {s['holds_stale']} |")
    per = by_perturbation(rows, controllers)
    lines += ["", "### Success rate per perturbation (tertiles of the sampled range)", "",
              "| perturbation | range | " + " | ".join(controllers) + " |", "|---|---|" + "---|" * len(controllers)]
    for key, d in per.items():
        label, unit = PERTURBATIONS[key]
        for i, b in enumerate(d["bins"]):
            cells = " | ".join(_f(None if b[c]["success_rate"] is None else 100 * b[c]["success_rate"], "{:.0f}%")
                               for c in controllers)
            lines.append(f"| {label} ({unit}) | {d['edges'][i]:.3g}..{d['edges'][i + 1]:.3g} | {cells} |")
    base = [c for c in controllers if c != "backstepping"]
    none = "- nowhere by >= 10 points of success rate in any tertile"
    w = wins(per, base)
    lines += ["", "### Where a baseline beats the backstepping law", ""]
    lines += [f"- {x}" for x in w] if w else [none]
    if "backstepping" in controllers and base:
        back = [x for c in base for x in wins(per, ("backstepping",), c)]
        lines += ["", "### Where the backstepping law beats a baseline", ""]
        lines += [f"- {x}" for x in back] if back else [none]
    return "\n".join(lines) + "\n"


def plot(rows: Sequence[dict], path: str, controllers: Sequence[str] = CONTROLLERS) -> None:
    """Success rate and median settle time vs each perturbation (bin centres), per controller."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = by_perturbation(rows, controllers)
    keys = list(per)
    cols = 6
    groups = (len(keys) + cols - 1) // cols
    fig, axes = plt.subplots(2 * groups, cols, figsize=(2.6 * cols, 2.5 * 2 * groups), squeeze=False)
    for j, key in enumerate(keys):
        d = per[key]
        top, bot = axes[2 * (j // cols)][j % cols], axes[2 * (j // cols) + 1][j % cols]
        x = [0.5 * (d["edges"][i] + d["edges"][i + 1]) for i in range(len(d["bins"]))]
        for c in controllers:
            sr = [b[c]["success_rate"] for b in d["bins"]]
            st = [b[c]["settle_p50_s"] for b in d["bins"]]
            top.plot(x, [100 * v if v is not None else math.nan for v in sr], "o-", label=c)
            bot.plot(x, [v if v is not None else math.nan for v in st], "o-", label=c)
        label, unit = PERTURBATIONS[key]
        bot.set_xlabel(f"{label} ({unit})", fontsize=7)
        top.set_ylim(-5, 105)
        for a in (top, bot):
            a.tick_params(labelsize=6)
        if j % cols == 0:
            top.set_ylabel("success (%)", fontsize=7)
            bot.set_ylabel("settle p50 (s)", fontsize=7)
    for j in range(len(keys), groups * cols):
        axes[2 * (j // cols)][j % cols].axis("off")
        axes[2 * (j // cols) + 1][j % cols].axis("off")
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

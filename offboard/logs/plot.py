"""Plot a flight log to PNG (matplotlib, Agg backend: headless).

plot_log(log_path, out_png): own logs are drawn from what was recorded; other logs are
replayed first (features from a virtual camera when target_ned_m is given) so the law's
values can be drawn. plot_series(series, out_png) draws a FlightSeries.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

from offboard.logs.series import FlightSeries
from offboard.vision.virtual import image_coordinates


# the error panel's floor: the engagement blend starts delta1 at exactly zero, and a floor far
# below a converged flight's errors (1e-4 .. 1e-2) would squeeze them into the top of the panel
LOG_FLOOR = 1e-6


def series_from_own_log(log) -> FlightSeries:
    """What an own log recorded (an OwnLog), as plot columns. Stops where the log is damaged."""
    s = FlightSeries()
    land_t: list[float] = []
    land_h: list[float] = []

    def add_status(st) -> None:
        s.add_status(st)
        h = (st.extra or {}).get("land_height_m")
        if h is not None:   # a landing: the profile's desired height above the pad (m)
            land_t.append(st.t_s)
            land_h.append(h)

    add = {"o": s.add_obs, "s": add_status, "c": s.add_command}
    for kind, payload in log.events():
        f = add.get(kind)
        if f is not None:
            f(payload)
        elif kind in ("tr", "fs", "fi"):
            s.add_event(kind, payload)
    meta = log.meta or {}
    cfg = log.config or {}
    if meta.get("target_ned_m") is not None:
        s.target_ned_m = tuple(meta["target_ned_m"])
    s.controller = meta.get("controller")
    s.desired_rel_m = tuple(cfg.get("desired", {}).get("position_m", (0.0, 0.0, -2.0)))
    s.mount_rpy_deg = tuple(cfg.get("camera", {}).get("mount_rpy_deg", (0.0, 0.0, 0.0)))
    s.legacy_clocks = int((log.header or {}).get("version", 1)) < 2  # v1 mixed clocks in tr/fs
    s.finish()
    s.land_profile = (land_t, land_h)
    return s


def plot_log(log_path: str | Path, out_png: str | Path, config_path: str | None = None,
             target_ned_m=None, with_error: bool = False):
    """Plot any supported log to out_png; returns the path written (with_error: and the
    damage found, as {'message', 'offset', 'kind': 'truncated'|'corrupt'}, or None). A
    damaged log is drawn up to the damage. LogError when it cannot be read at all."""
    from offboard.logs.format import LogTruncated, damage
    from offboard.logs.sources import open_log

    src = open_log(log_path)
    if src.kind == "offboard" and target_ned_m is None:
        series = series_from_own_log(src)
    else:
        from offboard.logs.features import VirtualCamera
        from offboard.logs.replay import replay, resolve_config

        cfg = resolve_config(src, config_path)
        feats = VirtualCamera(cfg, target_ned_m) if target_ned_m is not None else None
        series = replay(src, cfg, feats, collect=True).series
        if feats is None:
            series.notes.append(f"a .{src.kind} log has no image features: the commands drawn are the law's "
                                "level holds; give --target-ned N,E,D to replay it through a virtual camera")
    title = f"{Path(log_path).name} ({src.kind})"
    if getattr(series, "controller", None) not in (None, "backstepping"):
        title += f" [controller {series.controller}]"
    err = getattr(src, "error", None)
    if err is not None:
        title += f" - log {'cut' if isinstance(err, LogTruncated) else 'damaged'} at byte {err.offset}"
    path = plot_series(series, out_png, title=title)
    return (path, damage(err)) if with_error else path


def _gapped(t: list, ys: list, gap_s: float = 0.25) -> tuple[list, list]:
    """Insert a NaN where samples are more than gap_s apart, so lines break over holds."""
    if not t:
        return t, ys
    tt, yy = [t[0]], [ys[0]]
    for i in range(1, len(t)):
        if t[i] - t[i - 1] > gap_s:
            tt.append(t[i - 1])
            yy.append(math.nan)
        tt.append(t[i])
        yy.append(ys[i])
    return tt, yy


def _events(axes, series: FlightSeries) -> None:
    started: dict[str, float] = {}
    for t, kind, text in series.events:
        if kind == "fi":  # an injected fault: shaded from its start to its end
            label = text.split(" ")[1] if " " in text else text
            if text.endswith(" start"):
                started[label] = t
            elif label in started:
                t_start = started.pop(label)
                for ax in axes:
                    ax.axvspan(t_start, t, color="orange", alpha=0.18, lw=0)
            for ax in axes:
                ax.axvline(t, color="darkorange", lw=1.0, ls="--")
            continue
        for ax in axes:
            if kind == "fs":
                ax.axvline(t, color="red", lw=1.2, alpha=0.8)
            else:
                ax.axvline(t, color="0.5", lw=0.8, ls=":")


def _time_span(s: FlightSeries, pad: float = 0.02) -> tuple[float, float] | None:
    """The samples' time span (plus the events inside it, padded by 2 %), for the x axis."""
    ts = [t for t in (s.obs_t[:1] + s.obs_t[-1:] + s.cmd_t[:1] + s.cmd_t[-1:] + s.st_t[:1] + s.st_t[-1:]) if t > 0.0]
    if not ts:
        return None
    lo, hi = min(ts), max(ts)
    inside = [t for t, _k, _x in s.events if lo - 5.0 <= t <= hi + 5.0]
    lo, hi = min([lo] + inside), max([hi] + inside)
    d = max(hi - lo, 1.0) * pad
    return lo - d, hi + d


def _land_profile(ax, s: FlightSeries, pad_d_m: float, ref_d_m: float) -> None:
    """A landing's descent profile on the position panel (the desired D, dashed, in the
    panel's frame: pad at pad_d_m, the panel showing D - ref_d_m) and its touchdown."""
    lt, lh = getattr(s, "land_profile", ([], []))
    if not lt:
        return
    ax.plot(lt, [pad_d_m - h - ref_d_m for h in lh], color="tab:green", lw=1.4, ls="--", label="D profile")
    ax.axhline(pad_d_m - ref_d_m, color="k", lw=0.8, ls="-.")          # the pad's surface
    # the law's last step is where the land detector saw ground contact and the thrust was cut
    marks = [(lt[-1], "ground contact")]
    marks += [(t, "landed") for t, kind, text in s.events if kind == "tr" and text.startswith("land -> done")]
    for i, (t, label) in enumerate(marks):
        ax.axvline(t, color="k", lw=1.2)
        ax.annotate(label, (t, 0.04 + 0.12 * i), xycoords=("data", "axes fraction"), xytext=(3, 0),
                    textcoords="offset points", fontsize=8)


def plot_series(series: FlightSeries | None, out_png: str | Path, title: str = "") -> Path:
    """Draw the standard figure: errors and L, position error, attitude, rates, thrust, the
    target's image trajectory, with failsafes (red) and transitions (grey dotted) marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = series or FlightSeries()
    if s.raw_events and not s.events:
        s.finish()
    fig = plt.figure(figsize=(14, 11), dpi=80)
    gs = fig.add_gridspec(5, 2, width_ratios=(1.9, 1.0), hspace=0.12, wspace=0.18)
    ax_d = fig.add_subplot(gs[0, 0])
    ax_p = fig.add_subplot(gs[1, 0], sharex=ax_d)
    ax_a = fig.add_subplot(gs[2, 0], sharex=ax_d)
    ax_r = fig.add_subplot(gs[3, 0], sharex=ax_d)
    ax_t = fig.add_subplot(gs[4, 0], sharex=ax_d)
    ax_i = fig.add_subplot(gs[0:3, 1])
    ax_e = fig.add_subplot(gs[3:5, 1])
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")

    # 1. backstepping errors and the storage function, log scale
    if s.st_t:
        for i in range(4):
            ax_d.semilogy(*_gapped(s.st_t, [max(d[i], LOG_FLOOR) for d in s.delta]), color=colors[i], lw=1,
                          label=f"|δ{i + 1}|")
        ax_d.semilogy(*_gapped(s.st_t, [L if L > LOG_FLOOR else LOG_FLOOR for L in s.L]), color="k", lw=1.4, label="L")
        ax_d.legend(loc="lower left", ncol=5, fontsize=8)
    elif s.controller in ("ibvs", "pbvs"):
        # a baseline has no backstepping errors; what it sent is in the log folder's tlog
        ax_d.text(0.5, 0.5, f"{s.controller} flew: no backstepping errors or rate setpoints; its\n"
                  "SET_POSITION_TARGET_LOCAL_NED targets are in mavlink.tlog",
                  transform=ax_d.transAxes, ha="center", va="center")
    else:
        ax_d.text(0.5, 0.5, "no controller status in this log", transform=ax_d.transAxes, ha="center")
    ax_d.set_ylabel("errors, L")

    # 2. position error (NED): position minus desired position, when the target is known
    have_pos = [i for i, p in enumerate(s.pos) if p is not None]
    if have_pos:
        t = [s.obs_t[i] for i in have_pos]
        if s.target_ned_m is not None:
            ref = [s.target_ned_m[k] + (s.desired_rel_m or (0, 0, 0))[k] for k in range(3)]
            lab, ylab = ("N err", "E err", "D err"), "pos. error, estimate (m)"
        else:
            # what the autopilot's telemetry said (its EKF), not the truth a flight is judged by
            ref, lab, ylab = [0.0, 0.0, 0.0], ("N", "E", "D"), "position NED, estimate (m)"
        for k in range(3):
            ax_p.plot(t, [s.pos[i][k] - ref[k] for i in have_pos], color=colors[k], lw=1, label=lab[k])
        _land_profile(ax_p, s, ref[2] - (s.desired_rel_m or (0, 0, 0))[2] if s.target_ned_m is not None else 0.0,
                      ref[2] if s.target_ned_m is not None else 0.0)
        ax_p.axhline(0.0, color="0.7", lw=0.6)
        ax_p.legend(loc="upper right", ncol=3, fontsize=8)
        ax_p.set_ylabel(ylab)
    else:
        ax_p.text(0.5, 0.5, "no position in this log", transform=ax_p.transAxes, ha="center")

    # 3. attitude
    if s.obs_t:
        for k, lab in enumerate(("roll", "pitch", "yaw")):
            ax_a.plot(s.obs_t, [math.degrees(e[k]) for e in s.euler], color=colors[k], lw=1, label=lab)
        ax_a.legend(loc="upper right", ncol=3, fontsize=8)
    ax_a.set_ylabel("attitude (deg)")

    # 4. body rates: measured (solid) and commanded (dashed)
    for k, lab in enumerate(("p", "q", "r")):
        if s.obs_t:
            ax_r.plot(s.obs_t, [w[k] for w in s.rate], color=colors[k], lw=1, label=f"{lab} meas.")
        if s.cmd_t:
            ax_r.plot(s.cmd_t, [w[k] for w in s.cmd_rate], color=colors[k], lw=1, ls="--", label=f"{lab} sp.")
    if s.obs_t or s.cmd_t:
        ax_r.legend(loc="upper right", ncol=6, fontsize=7)
    ax_r.set_ylabel("rates (rad/s)")

    # 5. thrust command
    if s.cmd_t:
        ax_t.plot(s.cmd_t, s.cmd_thrust, color="tab:purple", lw=1.2, label="thrust sp.")
        ax_t.legend(loc="upper right", fontsize=8)
    ax_t.set_ylabel("thrust (0..1)")
    ax_t.set_xlabel("time (s, vehicle clock)")
    for ax in (ax_d, ax_p, ax_a, ax_r):
        ax.tick_params(labelbottom=False)
    for ax in (ax_d, ax_p, ax_a, ax_r, ax_t):
        ax.grid(True, alpha=0.3)
    _events((ax_d, ax_p, ax_a, ax_r, ax_t), s)
    span = _time_span(s)
    if span is not None:
        ax_t.set_xlim(*span)  # the flight fills the axis; events far off it are listed, not drawn

    # 6. image trajectory: normalised image coordinates of each target point
    seen = [b for b in s.bearings if b is not None]
    if seen:
        step = max(1, len(seen) // 2000)
        npts = len(seen[0])
        for j in range(npts):
            xy = [image_coordinates(b[j], s.mount_rpy_deg) for b in seen[::step] if len(b) > j]
            xy = [c for c in xy if c is not None]
            if not xy:
                continue
            c = colors[j % 4]
            ax_i.plot([c_[0] for c_ in xy], [c_[1] for c_ in xy], color=c, lw=1, label=f"point {j}")
            ax_i.plot(*xy[0], "o", color=c, ms=6)
            ax_i.plot(*xy[-1], "s", color=c, ms=7, mec="k")
        ax_i.set_aspect("equal", adjustable="datalim")
        ax_i.invert_yaxis()  # image convention: y down
        ax_i.legend(loc="upper right", fontsize=8)
        ax_i.set_title("target in the image (o start, ■ end)", fontsize=10)
    else:
        ax_i.text(0.5, 0.5, "no image features", transform=ax_i.transAxes, ha="center")
        ax_i.set_title("target in the image", fontsize=10)
    ax_i.set_xlabel("x / z (camera right)")
    ax_i.set_ylabel("y / z (camera down)")
    ax_i.grid(True, alpha=0.3)

    # 7. events list
    ax_e.axis("off")
    lines = [f"{t:8.2f} s  {text}" for t, _k, text in s.events[:18]]
    if len(s.events) > 18:
        lines.append(f"... and {len(s.events) - 18} more")
    notes = "".join(f"\n* {textwrap.fill(n, 60, subsequent_indent='  ')}" for n in s.notes)
    ax_e.text(0.0, 0.84, "events, vehicle time (red: failsafes, orange: injected faults)\n" + ("\n".join(lines) or "none") + notes,
              va="top", family="monospace", fontsize=8, transform=ax_e.transAxes)
    fs = [text for _t, k, text in s.events if k == "fs"]
    for t, k, text in s.events:
        if k == "fs" and (span is None or span[0] <= t <= span[1]):
            ax_d.annotate(text.replace("FAILSAFE ", ""), (t, 1.0), xycoords=("data", "axes fraction"),
                          xytext=(2, 3), textcoords="offset points", color="red", fontsize=8)
    fig.suptitle(title + (f"  [{len(fs)} failsafe(s)]" if fs else ""), fontsize=12)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return out

"""While the target is not seen the servo levels on the law's hover estimate; it never keeps
flying the last body rates (which rolled the vehicle past the tilt limit before)."""

import json
import math

import pytest

from offboard.cli import main
from offboard.frames import quat_to_euler



def _sent_while_blind(rows: list) -> "tuple[list, list]":
    """(the last command sent before the servo went blind, [(command, the observation it was
    sent on)] for every command sent while it was blind). 'When sent' is the log's line order:
    a command's own t is the sample it was computed for, so a repeated command keeps an old t
    and would fall outside a window chosen by t (the bug this test guards against).

    Blind starts at the first observation logged after the fault's start, not at the start
    row itself: the runner turns the camera off after the tick that crossed the start, so the
    tick after it may carry no new sample and repeat the command computed on the last frame
    the camera saw (in real time ticks come with and without a sample)."""
    fi = [i for i, r in enumerate(rows) if r[0] == "fi"]
    assert [rows[i][3] for i in fi] == ["start", "end"], [rows[i] for i in fi]
    first_blind = next(i for i in range(fi[0], fi[1]) if rows[i][0] == "o")
    before, sent, obs = None, [], None
    for i, r in enumerate(rows[:fi[1]]):
        if r[0] == "o":
            obs = r
        elif r[0] == "c":
            if i < first_blind:
                before = r
            else:
                sent.append((r, obs))
    return before, sent


@pytest.mark.parametrize("link", [
    pytest.param("inprocess", marks=pytest.mark.lockstep),
    # real time: ticks come with and without a new sample (the runner steps on arrival and on
    # its schedule), so the no-sample ticks of the blind window are exercised too
    pytest.param("pymavlink", marks=pytest.mark.realtime),
])
def test_commands_while_blind_level_the_vehicle(tmp_path, link):
    log = tmp_path / "log"
    # 0.4 s: shorter than the 0.5 s target timeout, so the servo rides it through
    argv = ["sim", "--link", link, "--fault", "target-loss@1:0.4", "--log", str(log), "--json", str(tmp_path / "s.json")]
    if link != "inprocess":
        from sitl.harness.loopback import free_port

        argv += ["--port", str(free_port("udp"))]
    assert main(argv) == 0
    assert json.loads((tmp_path / "s.json").read_text())["outcome"] == "converged"
    rows = [json.loads(line) for line in (log / "flight.jsonl").read_text().splitlines()]
    before, blind = _sent_while_blind(rows)
    assert len(blind) > 20 and all(o[5] is None for _, o in blind)  # ~0.4 s at 100 Hz, none saw the target
    for c, o in blind:
        # not the last servo command repeated: the old code kept flying it for the whole loss
        assert (c[2], c[3]) != (before[2], before[3]), (c, before)
        roll, pitch, _ = quat_to_euler(o[2])
        p, q, _ = c[2]
        # a level hold drives each tilt back toward zero: the rate has the opposite sign (or ~0)
        assert p * roll <= 1e-3 and q * pitch <= 1e-3, (c, math.degrees(roll), math.degrees(pitch))
    tilt = [max(abs(a) for a in quat_to_euler(o[2])[:2]) for _, o in blind]
    assert max(tilt) <= tilt[0] + math.radians(3.0)
    # one hold, not two taking turns: a tick without a new sample repeats the level hold
    # instead of the pre-servo hover stream (its height hold about the takeoff's height)
    thrust = [c[3] for c, _ in blind]
    assert max(thrust) - min(thrust) < 0.01, sorted(set(round(t, 3) for t in thrust))

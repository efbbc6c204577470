"""`offboard teach`, with the simulator as a source: `--sim N,E,D` takes off at N,E to -D on the
SITL, hovers, and teaches what the camera pipeline sees on its rendered frames there.

The product's command (offboard/commands/teach.py: --log, --image) takes the same arguments;
this entry point replaces it in the CLI so that --sim flies `sim --teach --camera images`
(this folder's `sim`) and prints the [desired] fragment on stdout (-o: to that file); every
other source is the product's own run.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
from pathlib import Path

from offboard.commands import teach as product

HELP = product.HELP
add_arguments = product.add_arguments


def sim_teach_args(args, out: str, json_path: str) -> argparse.Namespace:
    """The `sim` arguments of `teach --sim`: the defaults of sim's own parser, with the start,
    the flavour, the rendered camera, the teach output and window, the config and the camera
    calibration of the teach command; no log."""
    from sitl.harness.commands import sim

    parser = argparse.ArgumentParser(add_help=False)
    sim.add_arguments(parser)
    s = parser.parse_args([])
    s.autopilot, s.start, s.camera = args.autopilot, args.sim, "images"
    s.teach, s.teach_window = out, args.window
    s.no_log, s.json = True, json_path
    s.config, s.calibration = args.config, args.calibration
    return s


def run(args) -> int:
    if not args.sim:
        return product.run(args)
    from offboard.commands.common import parse_vec3
    from sitl.harness.commands import sim

    parse_vec3(args.sim, "--sim")  # a ConfigError naming the flag before anything flies
    with tempfile.TemporaryDirectory() as tmp:
        out = args.output or str(Path(tmp) / "taught.toml")
        with contextlib.redirect_stdout(sys.stderr):  # stdout is the fragment's
            rc = sim.run(sim_teach_args(args, out, str(Path(tmp) / "s.json")))
        if rc == 0 and not args.output:
            sys.stdout.write(Path(out).read_text())
    return rc

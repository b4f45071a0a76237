"""Run a visual-servoing scenario: a scenario file or a shipped scenario name.

Prints a summary (or one JSON object with --json); --plot draws the trajectory with
the camera's heading at the frames, --animate writes a GIF of the robot and both
camera views. `epiopt simulate --list` names the shipped scenarios
(epiopt/data/scenarios).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from ..errors import ScenarioError
from ..scenario import MEASUREMENTS, load_scenario, shipped_scenarios


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", metavar="FILE",
                        help="scenario TOML file, or the name of a shipped scenario")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios")
    parser.add_argument("--measurement", choices=MEASUREMENTS,
                        help="override the scenario's measurement")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="override the simulated time, seconds")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (the result summary)")
    parser.add_argument("--trajectory", action="store_true",
                        help="with --json: include the sampled trajectory")
    parser.add_argument("--plot", metavar="OUT.png", help="draw the trajectory")
    parser.add_argument("--animate", metavar="OUT.gif", help="write an animated GIF")
    parser.add_argument("--progress", action="store_true", help="show a progress bar")


def _summary(result) -> str:
    d = result.to_dict()
    x, y, a = d["final_pose"]
    lines = [
        f"scenario      {d['name']} ({d['measurement']}, {d['loop']} loop)",
        f"final pose    x = {x:.6g} m, y = {y:.6g} m, alpha = {a:.6g} deg",
        f"errors        position {d['position_error_m']:.3g} m, "
        f"heading {d['orientation_error_deg']:.3g} deg",
        f"converged     {'yes' if d['converged'] else 'no'}"
        + (f" (from t = {d['time_to_converge_s']:.4g} s)" if d["converged"] else ""),
        "phase switch  " + ("none" if d["phase_switch_s"] is None
                            else f"t = {d['phase_switch_s']:.4g} s"),
        f"frames        {d['frames']} ({d['failed_frames']} failed)"
        if d["loop"] == "sampled" else f"samples       {d['samples']}",
        f"ended         {d['stop_kind']}"
        + ("" if result.stop_kind.ended_normally else " (stopped by a rule)"),
        f"reason        {d['reason']}",
    ]
    return "\n".join(lines)


def run(args) -> int:
    if args.list:
        for name in shipped_scenarios():
            sc = load_scenario(name)
            print(f"{name:24s} {sc.description}")
        return 0
    if not args.scenario:
        raise ScenarioError("give --scenario FILE (or a shipped name; see --list)")
    from ..plotting.servo import animate_result, plot_trajectory
    from ..simulation import simulate

    scenario = load_scenario(args.scenario)
    overrides = {}
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ScenarioError(f"--duration must be positive, got {args.duration}")
        overrides["duration_s"] = args.duration
    if args.measurement:
        overrides["measurement"] = args.measurement
    if overrides:
        scenario = scenario.replace(**overrides)
    result = simulate(scenario, quiet=not args.progress)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = plot_trajectory(result, scene=scenario.scene)
        ax.figure.savefig(Path(args.plot), dpi=120)
        plt.close(ax.figure)
    if args.animate:
        import matplotlib

        matplotlib.use("Agg")
        animate_result(result, Path(args.animate), scenario=scenario)
    if args.json:
        json.dump(result.to_dict(trajectory=args.trajectory), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_summary(result))
    return 0

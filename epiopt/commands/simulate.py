"""Run a visual-servoing scenario: a scenario file or a shipped scenario name.

Prints a summary (or one JSON object with --json); --plot draws the trajectory with
the camera's heading at the frames, --animate writes a GIF of the robot and both
camera views (an existing file is replaced only with --overwrite). `epiopt simulate
--list` names the shipped scenarios (epiopt/data/scenarios).

Exit status: 0 when the run converged, 1 when it did not (including a run whose every
camera frame failed), 2 for bad input, 130 when interrupted.
"""

from __future__ import annotations

import json
import math
import sys

from ..errors import ScenarioError
from ..robots import ROBOTS
from ..scenario import CONTROLLERS, MEASUREMENTS, load_scenario, shipped_scenarios
from .outputs import add_overwrite_argument, check_output_file, plot_suffixes


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", metavar="FILE",
                        help="scenario TOML file, or the name of a shipped scenario")
    parser.add_argument("--list", action="store_true", help="list the shipped scenarios")
    parser.add_argument("--measurement", choices=MEASUREMENTS,
                        help="override the scenario's measurement")
    parser.add_argument("--robot", choices=ROBOTS,
                        help="override the scenario's robot (epiopt.robots)")
    parser.add_argument("--controller", choices=CONTROLLERS,
                        help="override the scenario's controller (paper: its laws; mpc: "
                        "epiopt.mpc)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="override the simulated time, seconds")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (the result summary)")
    parser.add_argument("--trajectory", action="store_true",
                        help="with --json: include the sampled trajectory, the measurements "
                             "and the frame log (each camera frame's estimate, its "
                             "std_deg and frame_time_s)")
    parser.add_argument("--plot", metavar="OUT.png",
                        help="draw the trajectory (the format from the file extension: "
                        ".png, .pdf, .svg, ...)")
    parser.add_argument("--animate", metavar="OUT.gif", help="write an animated GIF")
    add_overwrite_argument(parser)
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
    if args.trajectory and not args.json:
        raise ScenarioError("--trajectory adds the sampled trajectory to the JSON output: "
                            "it needs --json")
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
    for key in ("robot", "controller"):
        if getattr(args, key):
            overrides[key] = getattr(args, key)
    if overrides:
        scenario = scenario.replace(**overrides)
    plot = animation = None
    if args.plot:
        plot = check_output_file(args.plot, "--plot", plot_suffixes(),
                                 overwrite=args.overwrite)
    if args.animate:
        animation = check_output_file(args.animate, "--animate", (".gif",),
                                      overwrite=args.overwrite)
    result = simulate(scenario, quiet=not args.progress)
    written = {}
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ax = plot_trajectory(result, scene=scenario.scene)
        ax.figure.savefig(plot, dpi=120)
        plt.close(ax.figure)
        written["plot"] = str(plot)
    if animation is not None:
        import matplotlib

        matplotlib.use("Agg")
        animate_result(result, animation, scenario=scenario)
        written["animation"] = str(animation)
    if args.json:
        json.dump({**result.to_dict(trajectory=args.trajectory), **written}, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_summary(result))
        for key, path in written.items():
            print(f"{key:13s} {path}")
    return exit_code(result)


def exit_code(result) -> int:
    """The exit status of a run: 0 when it converged, 1 otherwise.

    A run that did not converge (it ended at its duration, was stopped by a rule, or
    every camera frame failed) is a run that did not succeed, whatever its summary says.
    """
    return 0 if result.converged else 1

"""Progress inside a figure and the up-front time estimate of `epiopt reproduce`.

References: a script that draws a known tqdm bar (3 steps) and prints known lines, the
durations recorded in the cache records of a first run, and the fake experiments folder
of conftest.py.
"""

from __future__ import annotations

import io
import json

from epiopt import reproduce as rp
from epiopt.commands.reproduce import estimate_line
from epiopt.reproduce import _pump

BAR_SCRIPT = '''\
import argparse, pathlib, sys, time
from tqdm import tqdm
p = argparse.ArgumentParser()
for flag in ("--out", "--jobs", "--scheduler"):
    p.add_argument(flag)
p.add_argument("--quick", action="store_true")
p.add_argument("--quiet", action="store_true")
a = p.parse_args()
print("a line on stderr", file=sys.stderr)
for _ in tqdm(range(3), desc="sweep of laws", disable=a.quiet, mininterval=0):
    time.sleep(0.05)
(pathlib.Path(a.out) / "data.json").write_text("{}")
print("done")
'''


def test_the_pump_turns_bars_into_callbacks_and_keeps_the_rest_in_the_log():
    text = (b"starting\n\rsweep:   0%|          | 0/4 [00:00<?, ?it/s]"
            b"\rsweep:  50%|#####     | 2/4 [00:01<00:01]\r  3/9 no bar\r"
            b"\r100%|##########| 4/4 [00:02<00:00]\nTraceback (most recent call last)\nend")
    seen, log = [], io.BytesIO()
    _pump(io.BufferedReader(io.BytesIO(text)), log, "fig11",
          lambda *a: seen.append(a))
    assert seen == [("fig11", "sweep", 0, 4), ("fig11", "sweep", 2, 4), ("fig11", "", 4, 4)]
    assert log.getvalue() == (b"starting\n100%|##########| 4/4 [00:02<00:00]\n"
                              b"Traceback (most recent call last)\nend\n")


def test_a_scripts_sweep_is_shown_while_it_runs(tmp_path):
    exp = tmp_path / "exp"
    exp.mkdir()
    (exp / "fig11_unknown_radius.py").write_text(BAR_SCRIPT)
    seen = []
    report = rp.reproduce(["fig11"], tmp_path / "out", experiments=exp,
                          progress=lambda *a: seen.append(a))
    assert report.exit_code == 0, report.runs[0].message
    assert seen[0][:2] == ("fig11", "sweep of laws") and seen[-1][2:] == (3, 3)
    log = (tmp_path / "out" / "fig11" / rp.LOG_FILE).read_text()
    assert "a line on stderr" in log and "done" in log and "0/3" not in log
    assert " --quiet" not in log.splitlines()[0]
    seen.clear()
    rp.reproduce(["fig11"], tmp_path / "out", experiments=exp, force=True)  # no callback
    log = (tmp_path / "out" / "fig11" / rp.LOG_FILE).read_text()
    assert log.splitlines()[0].endswith(" --quiet") and "sweep of laws" not in log


def test_the_estimate_comes_from_the_last_recorded_durations(fake, capsys):
    plans = []
    rp.reproduce(["fig11", "fig12"], fake.out, experiments=fake.dir, plan=plans.append)
    assert plans[0] == rp.Plan(("fig11", "fig12"), (), None, ("fig11", "fig12"))
    assert "estimated time: unknown" in estimate_line(plans[0])
    durations = {k: json.loads((fake.out / k / rp.CACHE_FILE).read_text())["duration_s"]
                 for k in ("fig11", "fig12")}
    rp.reproduce(["fig11", "fig12"], fake.out, experiments=fake.dir, plan=plans.append,
                 force=True, jobs=1)
    assert plans[1].to_run == ("fig11", "fig12") and plans[1].unknown == ()
    assert plans[1].estimate_s == sum(durations.values())
    rp.reproduce(["fig11", "fig12"], fake.out, experiments=fake.dir, plan=plans.append)
    assert plans[2] == rp.Plan((), ("fig11", "fig12"), None, ())
    # A --quick run is not estimated from a full run's durations.
    rp.reproduce(["fig11"], fake.out, experiments=fake.dir, plan=plans.append, quick=True)
    assert plans[3].unknown == ("fig11",)
    line = estimate_line(rp.Plan(("a", "b"), ("c",), 330.0, ("b",)))
    assert line == ("epiopt: 2 figure script(s) to run, 1 cached; estimated time: about "
                    "5 min 30 s (the last recorded durations; 1 never timed here (b) not "
                    "counted)")


def test_the_command_prints_the_estimate_and_quiet_stays_quiet(fake, capsys):
    from epiopt.cli import main

    argv = ["reproduce", "--experiments", str(fake.dir), "--out", str(fake.out), "fig11"]
    assert main(argv) == 0
    assert "1 figure script(s) to run, 0 cached; estimated time: unknown" in (
        capsys.readouterr().err)
    assert main([*argv, "--force", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and cap.out == ""

"""Progress of LIGGGHTS runs read from their step output: the parser on a synthetic log, the bar's
total refined by the decks' markers, and the runner feeding it from a stand-in binary (timeouts
and errors unchanged).  No LIGGGHTS physics here."""
import io as _io
import json
import re
import sys
import time
from pathlib import Path

import pytest

from dem.liggghts.progress import RunProgress, StepPlan, ThermoParser

# what LIGGGHTS prints on screen (stdout.txt) during a preparation: two runs (a wave of the pour,
# then the shaking after DEM_VIB_START), with the lines around the thermo rows that are not steps
LOG = """LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2021-01-01 by debian)
Reading restart file ...
INFO: Particle insertion ins: 20.000000 particle templates (mass 2.9e-03) per insertion
Setting up run at Fri Jan  1 00:00:00 2021

Memory usage per processor = 5.52 Mbytes
    Step           Time          Atoms        v_nbody         KinEng           c_hz         f_ts[1]        f_ts[2]
       0              0              0              0             -0              0              0              0
INFO: Particle insertion ins: inserted 20 particle templates (mass 2.9e-03) at step 1
     100          0.001            540             20      1.2e-05      0.0061       0.0012       0.0101
     200          0.002            540             20      1.1e-05      0.0049       0.0011       0.0099
WARNING: time-step is  18.300000 % of rayleigh time
     300          0.003            540             20      1.0e-05      0.0041       0.0011       0.0099
Loop time of 1.2 on 1 procs for 300 steps with 540 atoms, finish time Fri Jan  1 00:00:01 2021

DEM_VIB_START 400
Setting up run at Fri Jan  1 00:00:01 2021
    Step           Time          Atoms        v_nbody         KinEng           c_hz         f_ts[1]        f_ts[2]
     400          0.004            540             20      1.0e-05      0.0040       0.0011       0.0099
     500          0.005            540             20      1.0e-05      0.0039       0.0011       0.0099
Loop time of 1.0 on 1 procs for 100 steps with 540 atoms
DEM_END 500
"""


def feed_in_chunks(consumer, text, size=37):
    for k in range(0, len(text), size):  # chunks end mid-line, as a file being written does
        consumer(text[k:k + size])


def test_the_parser_reads_steps_and_markers_from_chunks():
    parser = ThermoParser()
    events = []
    feed_in_chunks(lambda t: events.extend(parser.feed(t)), LOG)
    assert events == [("step", 0), ("step", 100), ("step", 200), ("step", 300), ("DEM_VIB_START", 400),
                      ("step", 400), ("step", 500), ("DEM_END", 500)]
    assert ThermoParser().feed("  700  0.1  5\n") == []  # numbers outside a thermo block are not steps
    p = ThermoParser()
    assert p.feed("Step Atoms\n  7") == [] and p.feed("00 5\n") == [("step", 700)]  # a line cut in two


def test_the_bar_counts_steps_and_the_markers_refine_its_total():
    out = _io.StringIO()
    plan = StepPlan(start=0, end=10_000, dt=1e-5,
                    markers={"DEM_VIB_START": lambda v, k, step: v + 100, "DEM_END": lambda v, k, step: v})
    with RunProgress(plan, file=out, disable=False, desc="prepare x") as bar:
        seen = []
        for k in range(0, len(LOG), 37):
            bar.feed(LOG[k:k + 37])
            seen.append((bar.done, bar.total))
        assert (300, 10_000) in seen  # the estimate, until the shaking starts
        assert (400, 500) in seen  # DEM_VIB_START 400: the shaking's 100 steps are left
        assert bar.done == 500 and bar.total == 500 and bar.counts == {"DEM_VIB_START": 1, "DEM_END": 1}
    text = out.getvalue()
    assert "prepare x" in text and "100%" in text and "t = 0.005 of 0.005 s" in text
    # a restart: steps count from the restart's step
    plan = StepPlan(start=104_040, end=104_040 + 1000)
    bar = RunProgress(plan, disable=True)
    bar.feed("Step Atoms\n104040 5\n104540 5\n")
    assert (bar.done, bar.total) == (500, 1000)


def test_the_preparation_and_collapse_plans_come_from_their_decks(tmp_path, monkeypatch):
    from dem.liggghts.collapse import Collapse
    from dem.liggghts.preparation import Preparation
    from dem.liggghts.specs import column_spec
    from dem.store import RunDir
    from stage_records import finished_preparation

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = column_spec(0.4, height_tolerance=0.05, t_topup=1.0)
    stage = Preparation(spec, tmp_path)
    run = RunDir.init(*stage.location())
    plan, spp = stage.write_input(run).plan, spec.steps_per_period
    deck = (run.path / "prepare.in").read_text()
    # the first shaking runs in chunks; its length is in the comment above them
    shake = int(re.search(r"^# (\d+) steps in chunks of", deck, flags=re.M).group(1))
    rest = int(deck.split("# let the column come to rest on the (now still) plate\nrun ")[1].split()[0])
    assert plan.start == 0 and plan.end > shake + rest and plan.dt == spec.dt
    assert plan.markers["DEM_VIB_START"](5 * spp, 1, 5 * spp) == 5 * spp + shake + rest
    topup = plan.markers["DEM_TOPUP"](1, 1, 9 * spp)
    assert topup > 9 * spp + rest and plan.markers["DEM_END"](123, 1, 0) == 123
    finished_preparation(run.path, spec, bodies=140, steps=104040, column_height=0.0175)
    col = Collapse(run.path, spec, 2.0)
    col.check()
    crun = RunDir.init(*col.location())
    cplan = col.write_input(crun).plan
    timing = json.loads((crun.path / "timing.json").read_text())
    assert cplan.start == 104040 and cplan.end == timing["t0_step"] + timing["collapse_steps"]
    assert cplan.markers["DEM_STOP"](104040 + 7 * spp, 1, 0) == 104040 + 7 * spp  # a run that stops early


FAKE = """#!{python}
import sys, time
if "-h" in sys.argv:
    print("LIGGGHTS (Version FAKE 0.0, for tests)")
    sys.exit(0)
steps, pause = {steps}, {pause}
print("LIGGGHTS (Version FAKE 0.0)")
print("    Step  Atoms", flush=True)
for s in range(0, steps + 1, 100):
    print(f"  {{s:6d}}  540", flush=True)
    time.sleep(pause)
print("Loop time of 1 on 1 procs for {{steps}} steps with 540 atoms", flush=True)
{tail}
"""


def fake_binary(folder: Path, steps=1000, pause=0.02, tail="") -> str:
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "liggghts"
    exe.write_text(FAKE.format(python=sys.executable, steps=steps, pause=pause, tail=tail))
    exe.chmod(0o755)
    return str(exe)


def test_the_runner_feeds_the_bar_while_the_binary_runs(tmp_path):
    from dem.liggghts.runner import execute

    exe = fake_binary(tmp_path / "bin")
    run = tmp_path / "run"
    run.mkdir()
    (run / "x.in").write_text("# a deck\n")
    out = _io.StringIO()
    progress = RunProgress(StepPlan(0, 1000), file=out, disable=False, mininterval=0)
    t0 = time.time()
    execute(run, "x.in", exe, progress=progress)
    assert time.time() - t0 > 0.15  # it ran while the bar was fed
    assert progress.done == 1000 and progress.bar is None  # closed
    assert "1.00k/1.00k" in out.getvalue() and "100%" in out.getvalue()
    assert "Loop time" in (run / "stdout.txt").read_text()
    execute(run, "x.in", exe)  # quiet, as in campaigns


def test_timeouts_and_errors_are_reported_as_before_with_a_bar(tmp_path):
    from dem.liggghts.runner import LiggghtsRunError, execute

    run = tmp_path / "run"
    run.mkdir()
    (run / "x.in").write_text("# a deck\n")
    slow = fake_binary(tmp_path / "slow", steps=100_000, pause=0.05)
    for progress in (None, RunProgress(StepPlan(0, 100_000), disable=True)):
        t0 = time.time()
        with pytest.raises(LiggghtsRunError, match="timed out after 0.6 s"):
            execute(run, "x.in", slow, timeout=0.6, progress=progress)
        assert time.time() - t0 < 5  # killed at the limit
    failing = fake_binary(tmp_path / "failing", steps=200, tail='print("ERROR: Lost atoms (fake)")\nsys.exit(3)')
    with pytest.raises(LiggghtsRunError, match=r"exited with code 3: ERROR: Lost atoms \(fake\)"):
        execute(run, "x.in", failing, progress=RunProgress(StepPlan(0, 200), disable=True))


def test_a_failing_bar_never_stops_the_run(tmp_path):
    from dem.liggghts.runner import execute

    calls = []

    class Broken(RunProgress):
        def feed(self, text):
            calls.append(text)
            raise RuntimeError("a bug in the bar")

    exe = fake_binary(tmp_path / "bin", steps=600)
    run = tmp_path / "run"
    run.mkdir()
    (run / "x.in").write_text("# a deck\n")
    execute(run, "x.in", exe, progress=Broken(StepPlan(0, 600), disable=True))
    assert "Loop time" in (run / "stdout.txt").read_text()
    assert len(calls) == 1  # the bar was fed, failed, and was not fed again

"""Checkpoints of collapse and preparation runs: the file-level pieces (no LIGGGHTS; the resumes
themselves are in test_dem_liggghts.py)."""
import numpy as np
import pytest

from dem.errors import InputError
from dem.liggghts.checkpoint import (deck_digest, drop_resumed_series, fold_resumed_series, keep_attempt_logs,
                                     latest_checkpoint, read_series, remove_checkpoints, trim_frames)
from dem.liggghts.resume import check_checkpoint_every, checkpoint_plan
from dem.liggghts.specs import column_spec

HEAD = "# Time-averaged data for fix hphase\n# TimeStep c_hz v_nbody\n"


def series(path, steps, offset=0.0, tail=""):
    path.write_text(HEAD + "".join(f"{s} {0.01 + 1e-6 * s + offset:.8g} 13\n" for s in steps) + tail)


def test_the_deck_digest_ignores_comments_blank_lines_and_the_processor_layout_only():
    deck = "# made by dem 1.0\nprocessors 1 1 1\nrun 100\n\nfix a all nve\n"
    assert deck_digest(deck) == deck_digest("# made by dem 2.0 for another run\nprocessors * * 1\nrun 100\nfix a all nve")
    assert deck_digest(deck) != deck_digest(deck.replace("run 100", "run 101"))
    assert deck_digest(deck) != deck_digest(deck.replace("fix a all nve\n", ""))


def test_the_newest_complete_checkpoint_is_found_and_all_are_removed(tmp_path):
    assert latest_checkpoint(tmp_path) is None
    for name in ("checkpoint.900.restart", "checkpoint.10400.restart", "checkpoint.tmp", "checkpoint.x.restart"):
        (tmp_path / name).write_bytes(b"r")
    assert latest_checkpoint(tmp_path) == 10400  # not 900 (a string sort would give it), not the temporary one
    remove_checkpoints(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_folding_keeps_each_attempt_up_to_its_resume_step_and_drops_a_line_cut_short(tmp_path):
    # attempt 1 ran to step 700 (its last line cut short by the kill); the checkpoint is at 400
    series(tmp_path / "h_phase.txt", range(0, 701, 100), tail="800 0.0")
    series(tmp_path / "h_mean.txt", range(100, 701, 100))
    fold_resumed_series(tmp_path, None, 400)
    drop_resumed_series(tmp_path)
    assert read_series(tmp_path, "h_phase", None)[:, 0].tolist() == [0, 100, 200, 300, 400]
    assert (tmp_path / "h_phase.txt").read_text().startswith(HEAD)
    # attempt 2 resumed at 400 (its first row, at the resume step itself, is not kept) and ran to 1000,
    # its checkpoint at 900; attempt 3 resumes there
    series(tmp_path / "h_phase.resume.txt", range(400, 1001, 100), offset=1.0)
    series(tmp_path / "h_mean.resume.txt", range(500, 1001, 100), offset=1.0)
    fold_resumed_series(tmp_path, 400, 900)
    drop_resumed_series(tmp_path)
    phase = read_series(tmp_path, "h_phase", None)
    assert phase[:, 0].tolist() == list(range(0, 901, 100))
    assert np.all(phase[:5, 1] < 1) and np.all(phase[5:, 1] > 1)  # 0-400 from attempt 1, 500-900 from attempt 2
    assert read_series(tmp_path, "h_mean", None)[:, 0].tolist() == list(range(100, 901, 100))
    # attempt 3 writes from 900 on; the run's series joins them at its last resume step
    series(tmp_path / "h_phase.resume.txt", range(900, 1301, 100), offset=2.0)
    joined = read_series(tmp_path, "h_phase", 900)
    assert joined[:, 0].tolist() == list(range(0, 1301, 100))
    assert np.all(joined[-4:, 1] > 2) and np.all(joined[:-4, 1] < 2)


def test_folding_twice_at_the_same_step_changes_nothing(tmp_path):
    """An interruption between folding and recording the resume step: folding again is harmless."""
    series(tmp_path / "h_phase.txt", range(0, 701, 100))
    series(tmp_path / "h_mean.txt", range(100, 701, 100))
    series(tmp_path / "h_phase.resume.txt", range(200, 701, 100), offset=1.0)
    fold_resumed_series(tmp_path, 200, 500)
    once = (tmp_path / "h_phase.txt").read_text()
    fold_resumed_series(tmp_path, 200, 500)
    assert (tmp_path / "h_phase.txt").read_text() == once


def test_frames_after_the_checkpoint_are_removed(tmp_path):
    (tmp_path / "frames").mkdir()
    for s in (0, 5000, 10000, 15000):
        (tmp_path / "frames" / f"f_{s}.vtu").write_text("x")
        (tmp_path / "frames" / f"f_boundingBox_{s}.vtr").write_text("x")
    assert trim_frames(tmp_path, 10000) == 2
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        "f_0.vtu", "f_10000.vtu", "f_5000.vtu", "f_boundingBox_0.vtr", "f_boundingBox_10000.vtr", "f_boundingBox_5000.vtr"]


@pytest.mark.parametrize("n_chunks", [1, 2, 6, 7, 12, 13, 100])
def test_the_chunk_loop_checkpoints_every_second_and_never_at_its_end(n_chunks):
    spec = column_spec(0.4, chunk_periods=5)  # 30 Hz: a checkpoint every 6 chunks of 5 periods
    chunk = 5 * spec.steps_per_period
    plan = checkpoint_plan(spec, n_chunks * chunk, 1.0, 1000)
    assert plan.chunk_steps == chunk and plan.tail_steps == 0
    # rounds of 6 chunks end in a checkpoint; the last round (1-6 chunks) does not: the run's end is no checkpoint
    expected = {1: (0, 1), 2: (0, 2), 6: (0, 6), 7: (1, 1), 12: (1, 6), 13: (2, 1), 100: (16, 4)}[n_chunks]
    assert plan.chunks_per_round == 6 and (plan.rounds, plan.last_chunks) == expected
    assert plan.start == plan.older == 1000
    assert checkpoint_plan(spec, n_chunks * chunk, 0, 0).rounds == 0
    plain = plan.without_checkpoints()
    assert (plain.rounds, plain.chunks_per_round, plain.last_chunks) == (0, 0, n_chunks)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), 2e6, "1", True])
def test_a_bad_checkpoint_interval_is_refused(bad):
    with pytest.raises(InputError, match=r"checkpoint_every must be a number of simulated seconds in \[0, 1e6\]"):
        check_checkpoint_every(bad)


def test_each_interrupted_attempt_keeps_its_logs(tmp_path):
    for attempt in ("first", "second"):  # two attempts cut short after the same checkpoint
        (tmp_path / "log.liggghts").write_text(attempt)
        (tmp_path / "stdout.txt").write_text(attempt)
        keep_attempt_logs(tmp_path, 5000)
    assert (tmp_path / "log.to5000.liggghts").read_text() == "first"
    assert (tmp_path / "log.to5000.2.liggghts").read_text() == "second"
    assert (tmp_path / "stdout.to5000.2.txt").read_text() == "second" and not (tmp_path / "log.liggghts").exists()


def test_status_says_where_an_interrupted_collapse_resumes(tmp_path):
    from dem import io
    from dem.liggghts.checkpoint import checkpoint_note

    assert checkpoint_note(tmp_path) == ""
    io.write_json(tmp_path / "timing.json", {"t0_step": 1000, "dt": 1e-3, "collapse_steps": 40300})
    (tmp_path / "checkpoint.13300.restart").write_bytes(b"r")
    assert checkpoint_note(tmp_path) == "checkpoint at 12.3 of 40.3 s"


def test_folding_after_the_resume_step_was_recorded_changes_nothing(tmp_path):
    """Interrupted after timing.json took the step and before the next attempt wrote anything: the
    next resume folds with last == upto, and keeps the rows as they were."""
    series(tmp_path / "h_phase.txt", range(0, 501, 100))
    series(tmp_path / "h_mean.txt", range(100, 501, 100))
    series(tmp_path / "h_phase.resume.txt", range(200, 801, 100), offset=1.0)  # the attempt before, 200 -> 800
    before = (tmp_path / "h_phase.txt").read_text()
    fold_resumed_series(tmp_path, 500, 500)
    assert (tmp_path / "h_phase.txt").read_text() == before


def test_a_line_cut_to_its_step_is_not_kept(tmp_path):
    series(tmp_path / "h_phase.txt", range(0, 301, 100), tail="400\n")
    series(tmp_path / "h_mean.txt", range(100, 301, 100))
    fold_resumed_series(tmp_path, None, 400)
    assert read_series(tmp_path, "h_phase", None)[:, 0].tolist() == [0, 100, 200, 300]
    assert "\n400" not in (tmp_path / "h_phase.txt").read_text()


def test_a_fresh_start_removes_what_an_earlier_attempt_could_lend_it(tmp_path):
    from dem.liggghts.checkpoint import logged_h0, remove_attempt_outputs

    names = ["log.liggghts", "stdout.txt", "resume.in", "h_phase.txt", "h_mean.txt", "h_phase.resume.txt",
             "checkpoint.100.restart", "checkpoint.tmp", "restart_forced_liggghts_123.data", "log.to100.liggghts",
             "stdout.to100.2.txt"]
    for name in names + ["collapse.in", "timing.json", "params.json", "attempts.jsonl"]:
        (tmp_path / name).write_text("DEM_STOP 5\n")
    remove_attempt_outputs(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["attempts.jsonl", "collapse.in", "params.json", "timing.json"]
    assert logged_h0(tmp_path) is None
    (tmp_path / "log.to100.liggghts").write_text("x\nDEM_H0 0.00812345678901234\n")
    assert logged_h0(tmp_path) == 0.00812345678901234  # the first attempt's, at full precision


def test_a_resume_from_the_checkpoint_before_keeps_the_rows_up_to_it(tmp_path):
    """The last resume (from 600) failed; the next resumes from the checkpoint before, at 400."""
    series(tmp_path / "h_phase.txt", range(0, 601, 100))
    series(tmp_path / "h_mean.txt", range(100, 601, 100))
    fold_resumed_series(tmp_path, 600, 400)
    assert read_series(tmp_path, "h_phase", None)[:, 0].tolist() == [0, 100, 200, 300, 400]


def _prep_log(steps, vib=1000, waves=3, tail=""):
    """A preparation log: ``waves`` pour waves, the first shaking from ``vib``, a thermo row and a
    DEM_CHECKPOINT line at each of ``steps``, then ``tail``."""
    head = "".join(f"DEM_WAVE 0.02{k}\nINFO: Particle insertion ins: inserted 4 particle templates at step {k}\n"
                   for k in range(waves))
    body = "".join(f"{s} 0.1 13\nDEM_CHECKPOINT {s}\n" for s in steps)
    return head + f"DEM_VIB_START {vib}\n" + body + tail


def test_the_log_history_is_cut_at_each_resume_step_through_a_chain_of_attempts(tmp_path):
    from dem.liggghts.checkpoint import LOG_HISTORY, cut_log_history, log_history, pour_waves, vib_start

    # attempt 1: checkpoints at 2000 and 3000, then a top-up begun (cut short); it resumes from 3000
    (tmp_path / "log.liggghts").write_text(_prep_log([2000, 3000], tail="4000 0.1 13\nDEM_TOPUP 1\nDEM_WAVE\n"))
    kept = keep_attempt_logs(tmp_path, 3000)
    assert kept == tmp_path / "log.to3000.liggghts"
    cut_log_history(tmp_path, 3000, kept)
    hist = (tmp_path / LOG_HISTORY).read_text()
    assert hist.endswith("DEM_CHECKPOINT 3000\n") and "DEM_TOPUP" not in hist
    assert pour_waves(hist) == 3 and vib_start(hist) == 1000  # a top-up's waves do not count
    # attempt 2 (from 3000) writes a checkpoint at 4000 and fails; attempt 3 falls back to 3000 again
    (tmp_path / "log.liggghts").write_text("3000 0.1 13\n4000 0.1 13\nDEM_CHECKPOINT 4000\n5000 0.1 13\n")
    kept = keep_attempt_logs(tmp_path, 4000)
    cut_log_history(tmp_path, 4000, kept)
    cut_log_history(tmp_path, 4000, kept)  # again, as after an interruption before the plan recorded the step
    assert log_history(tmp_path).count("DEM_CHECKPOINT") == 3 and log_history(tmp_path).endswith("CHECKPOINT 4000\n")
    (tmp_path / "log.liggghts").write_text("ERROR: cannot open restart\n")  # the failed resume from 4000
    cut_log_history(tmp_path, 3000, keep_attempt_logs(tmp_path, 3000))
    assert (tmp_path / LOG_HISTORY).read_text() == hist
    with pytest.raises(ValueError, match="no DEM_CHECKPOINT 7000"):
        cut_log_history(tmp_path, 7000, None)


def test_a_checkpoint_without_its_log_line_and_an_attempt_that_got_going(tmp_path):
    from dem.liggghts.checkpoint import logged_checkpoint, ran_past

    log = tmp_path / "log.to2000.liggghts"
    log.write_text(_prep_log([2000]) + "3000 0.1 13\n")  # killed after checkpoint 3000, before its line
    assert logged_checkpoint(tmp_path, 2000, log) and not logged_checkpoint(tmp_path, 3000, log)
    assert ran_past(log, 2000) and not ran_past(log, 3000)
    failed = tmp_path / "log.liggghts"
    failed.write_text("LIGGGHTS (Version 3.8.0)\nread_restart checkpoint.3000.restart\nERROR: Invalid restart\n")
    assert not ran_past(failed, 0) and not ran_past(tmp_path / "missing", 0)


def test_a_resume_keeps_the_checkpoint_and_the_one_before_it(tmp_path):
    from dem.liggghts.checkpoint import checkpoint_steps, keep_newest_two

    for k in (1000, 2000, 3000, 4000):
        (tmp_path / f"checkpoint.{k}.restart").write_bytes(b"r")
    assert keep_newest_two(tmp_path, 3000) == 2000
    assert checkpoint_steps(tmp_path) == [2000, 3000]  # 4000 (a failed resume's) and 1000 (stale) go
    # none older: a step that names no file, so the deck's first new checkpoint keeps this one
    assert keep_newest_two(tmp_path, 2000) == -1 and checkpoint_steps(tmp_path) == [2000]


@pytest.mark.parametrize("t_prep", [0.1, 1.0, 20.0, 20.5])
def test_a_preparation_shakes_in_chunks_whatever_its_checkpoints(t_prep):
    from dem.liggghts.stage import period_steps

    spec = column_spec(0.4, t_prep=t_prep, chunk_periods=5)
    steps = period_steps(spec, t_prep + spec.ramp_periods / spec.f)
    on = checkpoint_plan(spec, steps, 1.0, "${now}")
    off = checkpoint_plan(spec, steps, 0, "${now}")
    chunk = 5 * spec.steps_per_period
    for plan in (on, off):
        assert plan.chunk_steps == chunk and plan.tail_steps < chunk and plan.older == "${now}"
        assert (plan.rounds * plan.chunks_per_round + plan.last_chunks) * chunk + plan.tail_steps == steps
        assert plan.chunks * chunk + plan.tail_steps == steps
    assert off.rounds == 0 and on.chunks_per_round == 6  # 1 s at 30 Hz: 6 chunks of 5 periods
    assert on.rounds == max(0, (steps // chunk - 1) // 6) and (on.last_chunks >= 1 or steps < chunk)


def test_status_says_where_an_interrupted_preparation_resumes(tmp_path):
    from dem import io
    from dem.liggghts.checkpoint import checkpoint_note

    io.write_json(tmp_path / "prep_plan.json", {"dt": 1e-3, "shake_steps": 20300})
    (tmp_path / "log.liggghts").write_text(_prep_log([13300]))
    (tmp_path / "checkpoint.13300.restart").write_bytes(b"r")
    assert checkpoint_note(tmp_path) == "checkpoint at 12.3 of 20.3 s of shaking"


def test_a_preparations_frames_after_the_checkpoint_are_removed(tmp_path):
    (tmp_path / "prep_frames").mkdir()
    for s in (900, 5000, 12000):
        (tmp_path / "prep_frames" / f"p_{s}.vtu").write_text("x")
    assert trim_frames(tmp_path, 5000, "prep_frames") == 1
    assert sorted(p.name for p in (tmp_path / "prep_frames").iterdir()) == ["p_5000.vtu", "p_900.vtu"]

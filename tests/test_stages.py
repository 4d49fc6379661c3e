"""The stages' pieces without LIGGGHTS: the decks' markers, the result records, the checkpoint plan
the templates read, and stages that keep no state between their steps."""
import json
import re
from dataclasses import fields
from pathlib import Path

import pytest

from dem.liggghts.markers import DEM_CHECKPOINT, DEM_STOP, DEM_VIB_START, DEM_WAVE, INTEGER_MARKERS, MARKERS
from dem.liggghts.results import CollapseResult, PreparationResult
from dem.liggghts.resume import CheckpointPlan
from dem.liggghts.specs import column_spec

from stage_records import finished_preparation
from test_collapse_outputs import synthetic_run
from test_dem_decks import finished_fake_prep, golden_context, golden_topup_context

TEMPLATES = Path(__file__).parent.parent / "templates"


def test_the_templates_print_exactly_the_markers_of_the_markers_module():
    printed = set()
    for path in TEMPLATES.glob("*.j2"):
        printed |= set(re.findall(r'^print "(DEM_[A-Z0-9_]+)\b', path.read_text(), flags=re.M))
    assert printed == set(MARKERS)
    assert all(name == m.name for name, m in MARKERS.items())


def test_the_markers_read_what_the_decks_print():
    log = ("DEM_WAVE 0.0211\nrun 100\nDEM_WAVE 0.0232\nDEM_VIB_START 5202\n100 0.1 3\nDEM_CHECKPOINT 31212\n"
           "DEM_WAVE 0.03\nDEM_STOP 41616\nDEM_STOP 46818\n")
    assert DEM_STOP.steps(log) == [41616, 46818] and DEM_VIB_START.first(log) == "5202"
    assert DEM_WAVE.count(DEM_VIB_START.before(log)) == 2 and DEM_WAVE.count(log) == 3  # the pour's, then all
    assert DEM_CHECKPOINT.line_end(log, 31212) == log.index("DEM_WAVE 0.03") and DEM_CHECKPOINT.line_end(log, 3121) is None
    assert DEM_STOP.first("no marker here\n") is None and not DEM_STOP.found("DEM_STOPPED 5\n")
    assert set(INTEGER_MARKERS) == set(MARKERS) - {"DEM_WAVE", "DEM_H0"}  # the others carry lengths in m


@pytest.mark.parametrize("context", [lambda: golden_context("prepare"), lambda: golden_context("collapse"),
                                     golden_topup_context])
def test_the_golden_contexts_give_the_checkpoint_plan_the_decks_read(context):
    assert set(context()["checkpoint"]) == {f.name for f in fields(CheckpointPlan)}


def test_a_collapse_record_is_typed_and_written_back_key_for_key(tmp_path):
    """The record read_collapse makes: every key a field of CollapseResult (none left to ``extra``),
    and its JSON, read back, the same keys in the same order."""
    from dem.liggghts.collapse import read_collapse

    res = read_collapse(synthetic_run(tmp_path))
    assert isinstance(res, CollapseResult) and res.extra == {}
    record = json.loads(json.dumps(res.to_json()))
    back = CollapseResult.from_json(record).to_json()
    assert back == record and list(back) == list(record)
    assert list(record)[:5] == ["lw", "gamma", "f", "collapse_set", "ramp"] and list(record)[-1] == "outputs"


def test_a_record_of_another_version_keeps_its_keys(tmp_path):
    spec = column_spec(0.4)
    rec = finished_preparation(tmp_path / "prep", spec, bodies=12, steps=3000, column_height=0.012)
    old = {k: v for k, v in rec.to_json().items() if k != "N_sym_mean_dem"}  # written before it existed
    old["t_from_ramp_end"] = True  # a key this version does not know
    (tmp_path / "prep" / "result.json").write_text(json.dumps(old))
    back = PreparationResult.load(tmp_path / "prep")
    assert back.N_sym_mean_dem is None and back.extra == {"t_from_ramp_end": True} and back.bodies == 12
    assert back.to_json()["t_from_ramp_end"] is True
    (tmp_path / "prep" / "column.restart").unlink()  # an output it needs is gone: not finished
    assert PreparationResult.load(tmp_path / "prep") is None


def test_a_collapse_reads_its_preparations_record_when_made_and_keeps_no_state_between_its_steps(
        tmp_path, monkeypatch):
    from dem.liggghts.collapse import Collapse

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = column_spec(0.4)
    prep = finished_fake_prep(spec, tmp_path)
    stage = Collapse(prep.path, spec, 2.0, collapse_set={"f": 20, "friction": 0.7})
    assert stage.prep == PreparationResult.load(prep.path) and stage.prep.bodies == 140
    assert stage.prep_spec == spec
    stage.check()
    assert stage.spec is spec and spec.f == 30.0  # check() leaves the given spec alone
    assert stage.collapse_spec.f == 20.0 and stage.collapse_spec.material.friction == 0.7
    state = dict(vars(stage))
    run = stage.run_dir()
    written = stage.write_input(run)
    assert vars(stage) == state  # neither location() nor write_input() set anything
    assert written.deck == "collapse.in" and written.plan.start == stage.prep.steps and written.reading is None
    with pytest.raises(Exception, match="not a finished preparation"):
        Collapse(tmp_path / "nowhere", spec, 2.0).run_dir()


def test_a_preparation_hands_its_reading_inputs_on_and_keeps_no_state(tmp_path, monkeypatch):
    from dem.liggghts.clump import clump_spheres
    from dem.liggghts.layout import pour_layout
    from dem.liggghts.preparation import Preparation

    monkeypatch.delenv("DEM_TEMPLATES", raising=False)
    spec = column_spec(0.4)
    stage = Preparation(spec, tmp_path)
    run = stage.run_dir()
    state = dict(vars(stage))
    written = stage.write_input(run)
    assert vars(stage) == state
    assert written.deck == "prepare.in" and (run.path / "prepare.in").exists()
    assert (written.reading.spheres == clump_spheres(spec)).all() and written.reading.layout == pour_layout(spec)

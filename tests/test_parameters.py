"""The column parameter table: every parameter checked, every bad input a one-line error, exit 2, nothing written."""
import math
import re
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest

from dem.cli import main
from dem.errors import InputError
from dem.liggghts.params import PARAMS, parse_overrides
from dem.liggghts.presets import PRESETS
from dem.liggghts.specs import ColumnSpec, Material, column_spec, parameter_table

DOCS = Path(__file__).parent.parent / "docs" / "dem.md"


def test_the_table_covers_every_field_of_the_spec_and_the_material():
    # the particle family (shape_spec) is a table set by --shape or a spec's shape entry, checked by its
    # own builder (tests/test_dem_shapes.py)
    spec_fields = {f.name for f in fields(ColumnSpec)} - {"material", "shape_spec"}
    mat_fields = {f.name for f in fields(Material)}
    assert {p.name for p in PARAMS if not p.material} == spec_fields
    assert {p.name for p in PARAMS if p.material} == mat_fields
    for p in PARAMS:
        assert p.kind in (int, float, str) and p.meaning
        for part in ([] if p.kind is str else p.range.split(" or ")):  # intervals, or single numbers
            assert re.fullmatch(r"[\[(]-?([\d.e+-]+|inf), -?([\d.e+-]+|inf)[\])]|-?[\d.e+-]+", part), p.range
    for preset, values in PRESETS.items():  # presets go by the same table
        column_spec(0.4, preset=preset)
        assert set(values) - {"material"} <= spec_fields and set(values.get("material", {})) <= mat_fields


def out_of_range(p):
    """Values just outside each finite end of each interval (or single number) of the parameter's
    range, that no other part of the range allows."""
    bad = []
    for part in p.range.split(" or "):
        if part[0] not in "([":
            lo = hi = float(part)
            part = f"[{part}, {part}]"
        else:
            lo, hi = (float(x) for x in part[1:-1].split(","))
        step = 1 if p.kind is int else 1e-9 * max(1.0, abs(lo), abs(hi) if math.isfinite(hi) else 0.0)
        if math.isfinite(lo):
            bad.append(lo if part[0] == "(" else lo - step)
        if math.isfinite(hi):
            bad.append(hi if part[-1] == ")" else hi + step)
    return [v for v in bad if not p.contains(v)]


@pytest.mark.parametrize("p", PARAMS, ids=lambda p: p.name)
def test_every_parameter_rejects_values_outside_its_range(p):
    if p.kind is str:
        with pytest.raises(InputError, match=rf"^{p.name} must be one of"):
            if p.name == "preset":
                column_spec(0.4, preset="huge")
            else:
                column_spec(0.4, **({"material": {p.name: "huge"}} if p.material else {p.name: "huge"}))
        return
    bad = out_of_range(p)
    assert bad, p.name
    for value in bad + ["abc", float("nan")] + ([2.5] if p.kind is int else []):
        args = {"lw": 0.4, "seed": 1, p.name: value}
        with pytest.raises(InputError, match=rf"^{p.name} must be .*in [\[(]") as err:
            column_spec(**args)
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("p", [p for p in PARAMS if p.kind is not str and p.name not in ("lw", "seed")],
                         ids=lambda p: p.name)
def test_every_parameter_accepts_the_value_the_table_allows(p):
    """Each range's inner side is allowed (the complement of out_of_range: a closed end itself,
    an open end's nearest inner value), and the default goes through parse_overrides to its place."""
    lo, hi = (float(x) for x in p.range[1:-1].split(","))
    step = 1 if p.kind is int else 1e-9 * max(1.0, abs(lo), abs(hi) if math.isfinite(hi) else 0.0)
    inside = ([lo if p.range[0] == "[" else lo + step] if math.isfinite(lo) else []) + \
             ([hi if p.range[-1] == "]" else hi - step] if math.isfinite(hi) else [])
    assert inside, p.name
    for value in inside:
        assert p.parse(value) == value and p.parse(repr(value)) == value
    default = getattr(column_spec(0.4).material if p.material else column_spec(0.4), p.name)
    assert parse_overrides([f"{p.name}={default!r}"]) == ({"material": {p.name: default}} if p.material
                                                            else {p.name: default})


def test_overrides_take_numbers_set_strings_and_a_material_table():
    over = parse_overrides({"youngs": 1e8, "t_prep": 5, "ramp_periods": 4.0, "material": {"friction": 0.3}})
    assert over == {"material": {"youngs": 1e8, "friction": 0.3}, "t_prep": 5.0, "ramp_periods": 4}
    assert isinstance(over["ramp_periods"], int)
    assert parse_overrides(["youngs=1e8", "ramp_periods = 4"]) == {"material": {"youngs": 1e8}, "ramp_periods": 4}
    spec = column_spec(0.4, preset="paper", friction=0.8)  # flat material keys refine the preset's material
    assert spec.material.youngs == 1e8 and spec.material.friction == 0.8
    for items, match in (([" youngs"], "KEY=VALUE"), (["bogus=1"], "unknown column parameter 'bogus'"),
                         (["frction=0.2"], "did you mean friction"), (["lw=0.3"], "set it with --lw"),
                         ({"restitution": True}, "restitution must be a number"),
                         ({"youngs": "1e8"}, "youngs must be a number .* got the string '1e8'"),
                         ({"material": {"friction": "0.3"}}, "friction must be a number .* got the string '0.3'"),
                         ({"material": {"t_prep": 1.0}}, "t_prep is not a material parameter")):
        with pytest.raises(InputError, match=match):
            parse_overrides(items)


def test_the_docs_table_is_the_generated_one():
    text = DOCS.read_text()
    table = text.split("<!-- column-parameters:begin -->\n", 1)[1].split("<!-- column-parameters:end -->", 1)[0]
    assert table == parameter_table()


def run_main(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors: one line, exit 2
        code = exc.code
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize("setting, name", [
    ("youngs=-5", "youngs"), ("youngs=abc", "youngs"), ("restitution=0", "restitution"), ("restitution=2", "restitution"),
    ("friction=-1", "friction"), ("dt_fraction=5", "dt_fraction"), ("ramp_periods=abc", "ramp_periods"),
    ("ramp_periods=2.5", "ramp_periods"), ("bogus=1", "bogus"), ("tube_diameter=0.001", "tube_diameter"),
    ("t_prep=1e300", "t_prep must be in (0, 1e5] s"),
    ("t_prep=3e4", "t_prep must be at most 2.752e+04 s (2^31 - 1 time steps"),  # LIGGGHTS's limit for one run
])
def test_bad_settings_stop_the_command_before_anything_is_written(setting, name, tmp_path, capsys):
    for command in (["prepare"], ["collapse", "--gamma", "2"]):
        code, err = run_main(["column", *command, "--lw", "0.4", "--set", setting, "--root", str(tmp_path / "runs")],
                             capsys)
        assert code == 2
        assert err.startswith("dem: error: ") and name in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("args, needle", [
    (["--gamma", "2", "--t-collapse", "-1"], "t_collapse"), (["--gamma", "20"], "gamma"), (["--gamma", ","], "gamma"),
    (["--gamma", "2", "--contact-windows", "0.5:9"], "contacts.windows"),
    (["--gamma", "2", "--templates", "/no/such/folder"], "templates"), (["--gamma", "2", "--jobs", "0"], "jobs"),
    (["--gamma", "2", "--collapse-set", "youngs=1e8"], "youngs cannot differ"),
    (["--gamma", "2", "--collapse-set", "f=0"], "f must be in (1, 1000] Hz"),
    (["--gamma", "2", "--collapse-set", "tangential=sticky"], "tangential must be one of"),
    (["--gamma", "2", "--collapse-set", "plate_half_width=0.03"], "plate_half_width must be >= the preparation's"),
    (["--gamma", "2", "--timeout", "-1"], "timeout must be"), (["--gamma", "2", "--timeout", "nan"], "timeout must be"),
    (["--gamma", "2", "--liggghts", ""], "--liggghts must name a LIGGGHTS binary"),
    (["--gamma", "2", "--liggghts", "/no/such/liggghts"], "LIGGGHTS binary '/no/such/liggghts' not found"),
])
def test_bad_collapse_arguments_write_nothing(args, needle, tmp_path, capsys):
    code, err = run_main(["column", "collapse", "--lw", "0.4", *args, "--root", str(tmp_path / "runs")], capsys)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not any((tmp_path / "runs").glob("prep-*"))


def test_an_empty_dem_liggghts_is_an_error_not_a_fall_back(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("DEM_LIGGGHTS", "")
    code, err = run_main(["column", "prepare", "--lw", "0.4", "--root", str(tmp_path / "runs")], capsys)
    assert code == 2 and err.strip() == ("dem: error: $DEM_LIGGGHTS is set but empty: name a LIGGGHTS binary, "
                                         "or unset it to use PATH")
    assert not (tmp_path / "runs").exists()
    assert not (tmp_path / "runs").exists()


def test_one_bad_value_per_type_through_the_real_command_line(tmp_path):
    """Exit status 2, one line, no traceback, nothing under --root: not a number, out of range, unknown key."""
    for setting, needle in (("youngs=abc", "youngs must be a number in (0, 1e12] Pa, got 'abc'"),
                            ("youngs=-5", "youngs must be in (0, 1e12] Pa, got -5"),
                            ("bogus=1", "unknown column parameter 'bogus'")):
        out = subprocess.run([sys.executable, "-m", "dem.cli", "column", "prepare", "--lw", "0.4", "--set", setting,
                              "--root", str(tmp_path / "runs")], capture_output=True, text=True, timeout=300)
        assert out.returncode == 2, out.stderr
        assert out.stderr.startswith(f"dem: error: {needle}") and len(out.stderr.strip().splitlines()) == 1
        assert "Traceback" not in out.stderr and not (tmp_path / "runs").exists()


def test_column_params_prints_the_table(capsys):
    assert main(["column", "params"]) == 0
    assert capsys.readouterr().out == parameter_table()


SPEC = 'name = "p"\nshapes = [0.4]\ngammas = [2.0]\n'


@pytest.mark.parametrize("overrides, needle", [
    ("youngs = -5", "youngs must be in"), ('youngs = "abc"', "youngs must be a number"), ("bogus = 1", "bogus"),
    ("f = 20.0", "f is a key of the spec"), ("ramp_periods = 2.5", "ramp_periods must be an integer"),
    ("[overrides.material]\nrestitution = 0.01", "restitution must be in (0.05, 1]"),
])
def test_campaign_overrides_go_by_the_table(overrides, needle, tmp_path, capsys):
    spec = tmp_path / "p.toml"
    spec.write_text(SPEC + "[overrides]\n" + overrides + "\n")
    code, err = run_main(["campaign", "status", str(spec), "--root", str(tmp_path / "runs")], capsys)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_campaign_material_table_and_flat_keys_agree(tmp_path):
    from dem.campaign import CampaignSpec

    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(SPEC + "[overrides]\nyoungs = 1e8\n")
    b.write_text(SPEC + "[overrides.material]\nyoungs = 1e8\n")
    assert CampaignSpec.from_toml(a).column(0.4, 0) == CampaignSpec.from_toml(b).column(0.4, 0)


def test_zero_workers_and_a_missing_mc_table_are_errors(tmp_path, capsys):
    spec = tmp_path / "p.toml"
    spec.write_text(SPEC)
    for argv, needle in ((["campaign", "run", str(spec), "--workers", "0"], "workers must be an integer in [1, "),
                         (["campaign", "run", str(spec), "--workers", "100000"], "(4 per core), got 100000"),
                         (["campaign", "run", str(spec), "--scheduler", ""], "--scheduler must be an address"),
                         (["campaign", "report", str(spec), "--mc", str(tmp_path / "none.csv")], "none.csv"),
                         # what reaches a job script is a plain word: no newline, quote or ';'
                         (["campaign", "sbatch", str(spec), "--time", "1:00\nrm -rf ~"], "argument --time: must match"),
                         (["campaign", "sbatch", str(spec), "--partition", "a;b"], "argument --partition: must match")):
        code, err = run_main(argv + ["--root", str(tmp_path / "runs")], capsys)
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("items, message", [
    ({"youngs": 1e8}, r"^youngs cannot differ between a preparation and its collapse .*a collapse may set f, "),
    ({"t_prep": 5}, r"^t_prep cannot differ"),
    ({"tangential": "none"}, r"^tangential must be one of history, no_history, got 'none'$"),
    ({"f": 0.5}, r"^f must be in \(1, 1000\] Hz, got 0.5$"),
    ({"fricton": 0.7}, r"did you mean friction\?"),
])
def test_a_collapse_may_set_only_the_vibration_and_the_contact_coefficients(items, message):
    from dem.liggghts.specs import check_collapse_set

    with pytest.raises(InputError, match=message):
        check_collapse_set(items)


def test_collapse_sets_are_flat_sorted_and_applied_to_a_copy():
    from dem.liggghts.specs import check_collapse_set, with_collapse_set

    assert check_collapse_set(["tangential=no_history", "f=15", "friction=0.7"]) == \
        {"f": 15.0, "friction": 0.7, "tangential": "no_history"}
    spec = column_spec(0.4)
    own = with_collapse_set(spec, {"f": 15, "friction": 0.7})
    assert (own.f, own.material.friction, own.material.wall_friction) == (15.0, 0.7, spec.material.wall_friction)
    assert (spec.f, spec.material.friction) == (30.0, 0.5)
    assert own.steps_per_period == 2 * spec.steps_per_period
    assert with_collapse_set(spec, {}) is spec


@pytest.mark.parametrize("make", [
    lambda: column_spec(0.4),
    lambda: column_spec(0.4, seed=2, preset="paper"),
    lambda: column_spec(0.15, seed=3, friction=0.3, rolling_friction=0.1, spacing=0.5, phi_prep=0.2, tangential="no_history"),
    lambda: column_spec(0.4, shape={"shape": "bent", "angle": 60}, tube_diameter=0.03),
])
def test_a_spec_is_rebuilt_from_its_record(make):
    """spec_of_record inverts ColumnSpec.normalised (what a preparation's params.json holds),
    parameters left out of the record at their defaults included."""
    import json

    from dem.liggghts.specs import spec_of_record

    spec = make()
    record = json.loads(json.dumps(spec.normalised()))
    assert spec_of_record(record) == spec


def test_a_report_or_comparison_that_is_refused_writes_nothing(tmp_path, capsys):
    spec = tmp_path / "p.toml"
    spec.write_text(SPEC)
    root = tmp_path / "runs"
    code, err = run_main(["campaign", "report", str(spec), "--root", str(root)], capsys)
    assert code == 2 and "no finished collapses to report" in err and not root.exists()
    code, err = run_main(["campaign", "compare", str(spec), "--out", str(tmp_path / "study")], capsys)
    assert code == 2 and "no finished collapses in any of" in err and not (tmp_path / "study").exists()
    (tmp_path / "notmc.csv").write_text("a,b\n1,2\n")
    code, err = run_main(["campaign", "report", str(spec), "--root", str(root), "--mc", str(tmp_path / "notmc.csv")],
                         capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "not a Monte Carlo sweep's table.csv (needs the columns lw, phi_f_mean, N_mean" in err
    report = tmp_path / "report"
    (report).mkdir()
    (report / "index.md").write_text("a campaign's report\n")
    code, err = run_main(["campaign", "compare", str(spec), "--out", str(report)], capsys)
    assert code == 2 and "holds a campaign report" in err and (report / "index.md").read_text() == "a campaign's report\n"


def test_the_protocol_preset_is_item_1s_protocol():
    """The promoted preset prepares the column exactly as studies/fidelity2/protocol.toml did (the
    quick preset with the experiment's preparation), with its 20 s records."""
    from dem.campaign import CampaignSpec

    item1 = CampaignSpec.from_toml(Path(__file__).resolve().parent.parent / "studies/fidelity2/protocol.toml")
    campaign = item1.column(0.4, 0).normalised()
    preset = column_spec(0.4, 1, "protocol").normalised()
    assert preset.pop("t_collapse") == item1.t_collapse == 20.0
    campaign.pop("t_collapse")
    assert campaign.pop("preset") == "quick" and preset.pop("preset") == "protocol"
    assert preset == campaign
    quick = column_spec(0.4, 1, "quick")
    assert (quick.t_prep, quick.phi_prep) == (0.3, 0.0)  # the quick preset stays the fast one

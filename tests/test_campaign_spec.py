"""Campaign specs, status records and tables: pure Python (no LIGGGHTS, no Dask)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
from campaign_specs import write_spec

from dem.campaign import CampaignSpec
from dem.errors import InputError


@pytest.mark.parametrize("shapes, expected", [
    ("{start = 0.1, stop = 0.7, step = 0.2}", [0.1, 0.3, 0.5, 0.7]),  # stop included when on the grid
    ("{start = 0.1, stop = 0.69, step = 0.2}", [0.1, 0.3, 0.5]),
    ("{start = 0, stop = 1.3, step = 0.108}", [round(0.108 * k, 10) for k in range(13)]),
    ("{start = 0.4, stop = 0.4, step = 1}", [0.4]),
])
def test_shapes_as_start_stop_step(tmp_path, shapes, expected):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nshapes = {shapes}\ngammas = [2.0]\n')
    assert CampaignSpec.from_toml(path).shapes == expected


@pytest.mark.parametrize("shapes, match", [
    ("{start = 0.1, stop = 0.7, step = 0}", "shapes.step must be a finite number > 0"),
    ("{start = 0.1, stop = 0.7}", "shapes must be a list or"),
    ("{start = 0.1, stop = nan, step = 0.1}", "shapes.stop must be a finite number"),
    ("{start = 0.1, stop = inf, step = 0.1}", "shapes.stop must be a finite number"),
    ("{start = 0.1, stop = 1.0, step = 1e-9}", "must give 1 to 10000 values"),
    ('[{shape = "c", lw = 0.4, arc_angle = 180, arc_segments = 8.9}]', "arc_segments must be a whole number"),
    ('[{shape = "c", lw = 0.4, arc_angle = 180, arc_segments = nan}]', "arc_segments must be a whole number"),
    ("{start = 0.1, stop = 2.0, step = 0.5}", r"lw must be 0 or in \[1e-06, 1.3\], got 1.6"),
])
def test_bad_shape_ranges_are_one_line_errors(tmp_path, shapes, match):
    path = tmp_path / "s.toml"
    path.write_text(f'name = "s"\nshapes = {shapes}\ngammas = [2.0]\n')
    with pytest.raises(InputError, match=match):
        CampaignSpec.from_toml(path)


@pytest.mark.parametrize("extra, match", [
    ("bogus = 1", "unknown column parameter"),
    ('phi_prep = "0.195"', "phi_prep must be a number in"),
    ('youngs = "1e8"', "youngs must be a number in"),
    ('friction = "0.7"', "friction must be a number in"),
])
def test_bad_overrides_are_input_errors(tmp_path, extra, match):
    """A TOML string is not a number, even one that reads as a number ("1e8")."""
    with pytest.raises(InputError, match=re.escape(match) + ("" if "unknown" in match else
                                                             r".*got the string '.*' \(write it without quotes\)$")):
        CampaignSpec.from_toml(write_spec(tmp_path, "x", extra))


def test_bad_specs_give_one_line_errors(tmp_path):
    (tmp_path / "a.toml").write_text('name = "a"\nshapes = [0.4]\ngammas = [20]\n')
    (tmp_path / "b.toml").write_text('name = "b"\nshapes = [0.4]\n')
    (tmp_path / "c.toml").write_text('name = "c"\nshapes = [0.4]\ngammas = [2]\ncolour = "red"\n')
    (tmp_path / "d.toml").write_text('name = [')
    (tmp_path / "e.toml").write_text('name = "e"\nshapes = [0.4]\ngammas = [2]\ntube_removal = "yank"\n')
    for name, needle in (("a", "gamma must be in"), ("b", "gammas is required"), ("c", "unknown keys"),
                         ("d", "not valid TOML"), ("missing", "no such file"), ("e", "tube_removal must be one of")):
        out = subprocess.run([sys.executable, "-m", "dem.cli", "campaign", "status", str(tmp_path / f"{name}.toml")],
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 2, name
        assert len(out.stderr.strip().splitlines()) == 1 and needle in out.stderr, (name, out.stderr)


def test_example_specs_are_valid():
    root = Path(__file__).parent.parent / "examples"
    quick = CampaignSpec.from_toml(root / "quick.toml")
    paper = CampaignSpec.from_toml(root / "paper.toml")
    assert (len(quick.shapes), len(quick.gammas), quick.replicas) == (3, 2, 3)
    assert (len(paper.gammas), paper.replicas, paper.preset) == (6, 4, "paper")


def test_study_specs_are_valid_and_share_one_store_per_study():
    studies = Path(__file__).parent.parent / "studies"
    specs = {p: CampaignSpec.from_toml(p) for p in sorted(studies.rglob("*.toml"))}
    assert len(specs) >= 10
    stores = {p.relative_to(studies).parent.name + "/" + s.name: s.root() for p, s in specs.items()}
    assert stores.pop("fidelity/shapes") == Path("runs/quick")  # extends examples/quick.toml's store
    for study, store in (("fidelity", "runs/fidelity"), ("fidelity2", "runs/fidelity2")):
        assert {v for k, v in stores.items() if k.startswith(study + "/")} == {Path(store)}


def test_shape_table_recovers_delta_from_synthetic_collapses(rng):
    import numpy as np
    import pandas as pd

    from postprocess.reports import shape_table

    rows = []
    for lw, delta in ((0.2, 6.0), (0.4, 9.0)):
        for rep in range(4):
            for g in (1.5, 2.0, 2.5, 3.0):
                t = np.exp(delta / g) / 30 * np.exp(rng.normal(scale=0.05))
                t50 = 0.7 * t
                cens = t50 > 3.0  # a 3 s record: the slowest collapses are lower bounds
                rows.append({"lw": lw, "replica": rep, "gamma": g, "tau": t, "t50": min(t50, 3.0),
                             "t50_censored": cens, "tau_censored": False, "tau_fit": t, "tau_lower_bound": None,
                             "beta": 1.0, "floor": None, "phi_f": 0.2, "N_mean_dem": 4.0})
    tidy = pd.DataFrame(rows)
    table = shape_table(tidy, 30.0)
    assert tidy[tidy.lw == 0.4].t50_censored.sum() == 4  # every Gamma = 1.5 run of l/w 0.4
    for lw, delta in ((0.2, 6.0), (0.4, 9.0)):
        r = table[table.lw == lw].iloc[0]
        assert r.delta_tau_lo < delta < r.delta_tau_hi
        # t50 = 0.7 tau: the free-intercept slope is Delta, the intercept ln 0.7
        assert r.slope_t50_lo < delta < r.slope_t50_hi and r.slope_t50_hi - r.slope_t50_lo < 2.0
        assert abs(r.intercept_t50 - np.log(0.7)) < 0.2
        assert r.slope_tau_lo < delta < r.slope_tau_hi


def test_a_retried_failure_shows_as_running(tmp_path):
    from dem import io
    from dem.store import RunDir

    run = RunDir(tmp_path / "prep-x")
    run.path.mkdir()
    run.end("LIGGGHTS exit code 1")
    assert run.state()["state"] == "failed"
    run.mark_running()  # the next campaign run retries it
    assert run.state()["state"] == "running"
    io.write_json(run.path / "result.json", {})
    run.end(None)
    assert run.state()["state"] == "done" and not (run.path / "failed.json").exists()


@pytest.mark.parametrize("line, needle", [
    ("replicas = 2.5", "replicas must be an integer"), ('replicas = "3"', "replicas must be an integer"),
    ('f = "fast"', "f must be a number"), ('gammas = ["x"]', "gammas must be a list of numbers"),
    ("shapes = 0.4", "shapes must be a list"), ("overrides = 3", "overrides must be a table"),
    ("seed = 300", "seed must be in [0, 250]"), ("preset = 1", "preset must be a string"),
    ("replicas = 252", "replicas must be an integer in [1, 250] (seed + replicas - 1 <= 250"),
    ("replicas = 100000000000", "replicas must be an integer in [1, 250]"),
    ("replicas = inf", "replicas must be an integer"), ("seed = nan", "seed must be an integer"),
    ("gammas = [nan]", "gamma must be in (0, 10]"),
    ("gammas = [2.0, 3.0, 2.0]", "gammas must not repeat a value (each Gamma is one run per fill), got 2 twice"),
    ("shapes = [0.4, 0.4]", "shapes must not repeat a particle (its runs would be counted twice): 0.4 and 0.4"),
    ('shapes = [0.4, {shape = "u", lw = 0.4}]', "shapes must not repeat a particle"),
    ('name = "../../escaped"', "name must be 1 to 100 letters"), ('name = ""', "name must be 1 to 100 letters"),
    ("name = 123", "name must be a string"), ('name = "a;b c"', "name must be 1 to 100 letters"),
    ('store = ""', "store must be a non-empty path"),
    ('t_collapse_at = {"2.0" = true}', "t_collapse_at: '2.0' = True is not gamma = seconds"),
    ('t_collapse_at = {"2.0" = "40"}', "is not gamma = seconds"),
])
def test_badly_typed_spec_keys_are_one_line_errors(tmp_path, line, needle):
    base = {"name": '"t"', "shapes": "[0.4]", "gammas": "[2.0]"}
    key = line.split(" = ")[0]
    text = "\n".join(f"{k} = {v}" for k, v in base.items() if k != key) + "\n" + line + "\n"
    path = tmp_path / "t.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=re.escape(needle)):
        CampaignSpec.from_toml(path)


def test_a_spec_path_that_cannot_be_read_is_a_one_line_error(tmp_path):
    with pytest.raises(InputError, match="cannot be read"):
        CampaignSpec.from_toml(tmp_path)  # a directory
    (tmp_path / "latin1.toml").write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(InputError, match="not valid TOML"):
        CampaignSpec.from_toml(tmp_path / "latin1.toml")

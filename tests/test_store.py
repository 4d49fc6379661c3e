"""Run identity: pinned names, template overrides and the deck version in the hash, software.json."""
import json
from pathlib import Path

import pytest

from dem.errors import InputError
from dem.liggghts import deck
from dem.liggghts.params import parse_overrides
from dem.liggghts.specs import column_spec
from dem.liggghts.rundirs import collapse_dir, collapse_params, prepare_dir, prepare_params
from dem.store import param_hash

import fake_liggghts

# Computed with the code that made the existing stores: a change to the normalisation (or to a
# default) that would rename every run directory fails here.
PINNED = {
    "quick": ("prep-lw0.400-s1-2d974b67e4935e6e", "collapse-g2.000-8824c2d5cb231e5e"),
    # renamed on purpose when the paper preset began to prepare to the target height
    # (phi_prep, height_tolerance); no paper-preset store existed
    "paper": ("prep-lw0.400-s2-3eb05d9766574783", "collapse-g1.500-a04fe8af84ee99c6"),
    "overrides": ("prep-lw0.150-s3-ecf7dc6d84c842f7", "d490ed73f839a5a1"),
}


@pytest.fixture(autouse=True)
def no_template_override(monkeypatch):
    monkeypatch.delenv("DEM_TEMPLATES", raising=False)


def test_pinned_run_names():
    quick = prepare_dir("r", column_spec(0.4))
    assert quick.name == PINNED["quick"][0]
    assert param_hash(prepare_params(column_spec(0.4))) == "2d974b67e4935e6e"
    assert collapse_dir(quick, 2.0, 1.0).name == PINNED["quick"][1]
    paper = prepare_dir("r", column_spec(0.4, seed=2, preset="paper"))
    assert paper.name == PINNED["paper"][0]
    assert collapse_dir(paper, 1.5, 1200.0, tube_removal="lift").name == PINNED["paper"][1]
    spec = column_spec(0.15, seed=3, material={"friction": 0.3, "rolling_friction": 0.1}, spacing=0.5, phi_prep=0.2,
                       height_tolerance=0.05)
    assert prepare_dir("r", spec).name == PINNED["overrides"][0]
    contacts = {"windows": [[0.5, 0.2]], "every": 50}
    assert param_hash(collapse_params(PINNED["overrides"][0], 3.0, 2.0, 10, "kept", contacts)) == PINNED["overrides"][1]
    # the same through a campaign's overrides (flat material keys; --set's strings)
    assert prepare_dir("r", column_spec(0.15, 3, friction=0.3, rolling_friction=0.1, spacing=0.5, phi_prep=0.2,
                                        height_tolerance=0.05)).name == PINNED["overrides"][0]
    flags = ["friction=0.3", "rolling_friction=0.1", "spacing=0.5", "phi_prep=0.2", "height_tolerance=0.05"]
    assert prepare_dir("r", column_spec(0.15, 3, **parse_overrides(flags))).name == PINNED["overrides"][0]


def override(tmp_path, name="tpl", comment="# an override\n"):
    folder = tmp_path / name
    folder.mkdir()
    shipped = Path(deck.__file__).parent.parent.parent / "templates" / "collapse.lmp.j2"
    (folder / "collapse.lmp.j2").write_text(comment + shipped.read_text())
    return folder


def test_a_template_override_enters_the_identity(tmp_path, monkeypatch):
    spec = column_spec(0.4)
    default = param_hash(prepare_params(spec))
    tpl = override(tmp_path)
    digest = deck.templates_digest(str(tpl))
    assert prepare_params(spec, str(tpl))["templates"] == digest and len(digest) == 16
    assert param_hash(prepare_params(spec, str(tpl))) != default
    assert collapse_params("p", 2.0, 1.0, template_dir=str(tpl))["templates"] == digest
    # another content, another identity; the environment variable counts like --templates
    other = override(tmp_path, "tpl2", "# another override\n")
    assert deck.templates_digest(str(other)) != digest
    monkeypatch.setenv("DEM_TEMPLATES", str(tpl))
    assert prepare_dir("r", spec).name == prepare_dir("r", spec, str(tpl)).name != PINNED["quick"][0]
    monkeypatch.delenv("DEM_TEMPLATES")
    # a folder that overrides nothing changes nothing
    (tmp_path / "empty").mkdir()
    assert "templates" not in prepare_params(spec, str(tmp_path / "empty"))
    with pytest.raises(InputError, match="templates must be a folder"):
        prepare_params(spec, str(tmp_path / "missing"))


def test_the_deck_version_enters_the_identity_once_raised(monkeypatch):
    spec = column_spec(0.4)
    assert deck.DECK_VERSION == 1 and "deck_version" not in prepare_params(spec)
    monkeypatch.setattr(deck, "DECK_VERSION", 2)
    assert prepare_params(spec)["deck_version"] == 2
    assert prepare_dir("r", spec).name != PINNED["quick"][0]
    assert collapse_dir("r/p", 2.0, 1.0).name != PINNED["quick"][1]


def test_runs_rendered_from_an_override_get_their_own_directory_and_record(tmp_path):
    """With the stand-in binary: a default run, then the same column with an override of the
    collapse template: not the default's result, another directory, and software.json says why."""
    from dem.liggghts.collapse import collapse
    from dem.liggghts.preparation import prepare

    exe = str(fake_liggghts.install(tmp_path / "bin"))
    spec = column_spec(0.4, t_prep=2 / 30, t_settle=0.02, t_rest=1 / 30, t_collapse=4 / 30, ramp_periods=2,
                       column_height=0.006, tube_diameter=0.018, plate_half_width=0.04)
    root = tmp_path / "runs"
    prep = prepare(spec, root, exe)
    assert Path(prep.run_dir) == prepare_dir(root, spec)
    plain = collapse(prep.run_dir, spec, 2.0, binary=exe)
    tpl = override(tmp_path)
    other = collapse(prep.run_dir, spec, 2.0, binary=exe, template_dir=str(tpl))
    assert other.run_dir != plain.run_dir
    assert Path(other.run_dir, "collapse.in").read_text().startswith("# an override")
    soft = json.loads(Path(other.run_dir, "software.json").read_text())
    assert soft["templates"] == deck.templates_digest(str(tpl)) and soft["deck_version"] == deck.DECK_VERSION
    assert len(soft["deck_sha256"]) == 64
    assert json.loads(Path(plain.run_dir, "software.json").read_text())["templates"] is None
    # and each is found again by its own identity
    again = collapse(prep.run_dir, spec, 2.0, binary=exe, template_dir=str(tpl))
    assert again.run_dir == other.run_dir


def test_a_sweep_point_is_reused_when_its_parameters_differ_only_in_type(tmp_path):
    """The Monte Carlo sweep's points and the run directories share one identity rule (param_hash):
    1 and 1.0 are the same parameter; another value, or a record without parameters, is not reused."""
    from dem import io
    from dem.sweep import load_if_valid

    path = tmp_path / "ev.json"
    io.write_json(path, {"params": {"lw": 0.4, "samples": 1000, "seed": 1}, "v_e": 400.0})
    assert load_if_valid(path, {"lw": 0.4, "samples": 1000.0, "seed": 1})["v_e"] == 400.0
    assert load_if_valid(path, {"lw": 0.4, "samples": 1001, "seed": 1}) is None
    io.write_json(path, {"v_e": 400.0})
    assert load_if_valid(path, {"lw": 0.4}) is None
    path.write_text("[1, 2]")
    assert load_if_valid(path, {"lw": 0.4}) is None

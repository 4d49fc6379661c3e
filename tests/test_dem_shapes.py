"""Particle families in the DEM column and in campaign specs."""
import numpy as np
import pytest

from dem.campaign import CampaignSpec, campaign_status
from dem.errors import InputError
from dem.liggghts.clump import sphere_chain
from dem.liggghts.specs import column_spec
from dem.liggghts.rundirs import prepare_dir

from geometry_refs import point_segment_distance

FAMILIES = [({"shape": "z"}, "z"), ({"shape": "bent", "angle": 60}, "bent60"),
            ({"shape": "c", "arc_angle": 180}, "c180"),
            ({"shape": "polyline", "vertices": "0,4.76;0,0;14,0;14,4.76"}, None)]


def test_u_runs_keep_their_names_whatever_the_shape_argument():
    name = prepare_dir("runs", column_spec(0.4)).name  # pinned in test_store.py
    assert prepare_dir("runs", column_spec(0.4, shape={})).name == name
    assert prepare_dir("runs", column_spec(0.4, shape=None)).name == name


@pytest.mark.parametrize("shape, label", FAMILIES)
def test_each_family_names_its_runs_and_its_clump_follows_its_centre_line(shape, label):
    lw = 0.0 if shape["shape"] == "polyline" else 0.4
    spec = column_spec(lw, shape=shape)
    name = prepare_dir("runs", spec).name
    if label:
        assert name.startswith(f"prep-{label}-lw0.400-s1-")
    else:
        assert name.startswith("prep-poly-") and spec.shape.name == "polyline"
    spheres = sphere_chain(spec.shape, spec.D)
    segs = spec.shape.segments
    gaps = [min(point_segment_distance(p, a, b) for a, b in segs) for p in spheres[:, :3]]
    assert max(gaps) < 1e-9 * spec.w  # every sphere centre on the centre line
    assert np.allclose(spheres[:, 3], spec.D / 2)
    ends = {tuple(np.round(p, 12)) for s in segs for p in s}
    centres = {tuple(np.round(p, 12)) for p in spheres[:, :3]}
    assert ends <= centres  # the chain reaches every vertex
    # spacing at most D along each segment
    for a, b in segs:
        on = sorted(np.dot(p - a, (b - a) / np.linalg.norm(b - a)) for p in spheres[:, :3]
                    if point_segment_distance(p, a, b) < 1e-9 * spec.w)
        assert np.max(np.diff(on)) <= spec.D * (1 + 1e-9)


def test_the_u_given_as_a_polyline_builds_the_u_clump():
    u = column_spec(0.34)
    poly = column_spec(0.0, shape={"shape": "polyline", "vertices": [[0, 4.76], [0, 0], [14, 0], [14, 4.76]]})
    a = sphere_chain(u.shape, u.D)
    b = sphere_chain(poly.shape, poly.D)
    assert len(a) == len(b)
    key = lambda s: np.lexsort(np.round(s[:, :3] / u.D, 9).T)  # noqa: E731
    assert np.allclose(a[key(a)], b[key(b)], atol=1e-12)
    assert poly.shape.volume == pytest.approx(u.shape.volume, rel=1e-12)


@pytest.mark.parametrize("shape, match", [
    ({"shape": "bent", "angle": 200}, "angle"),
    ({"shape": "bent"}, "angle is required"),
    ({"shape": "hook"}, "shape must be one of"),
    ({"shape": "z", "angel": 3}, "unknown keys"),
    ({"shape": "polyline", "vertices": "0,0;1"}, "vertices"),
    ({"shape": "c", "arc_angle": "wide"}, "arc_angle"),
])
def test_bad_shapes_are_one_line_errors(shape, match):
    with pytest.raises(InputError, match=match) as err:
        column_spec(0.0 if shape["shape"] == "polyline" else 0.4, shape=shape)
    assert "\n" not in str(err.value)


def test_a_flat_section_is_for_the_u_only():
    column_spec(0.4, section_width=2.0)
    with pytest.raises(InputError, match="section_width > section_thickness"):
        column_spec(0.4, shape={"shape": "z"}, section_width=2.0)


def test_campaign_specs_take_shape_tables_and_numbers(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\nshapes = [0.4, {shape = "z", lw = 0.4}, {shape = "bent", lw = 0.4, angle = 60}]\n'
                    'gammas = [2.0, 3.0]\nreplicas = 2\n')
    spec = CampaignSpec.from_toml(path)
    assert [(lw, sh) for lw, sh in spec.particles()] == [(0.4, {}), (0.4, {"shape": "z"}),
                                                         (0.4, {"shape": "bent", "angle": 60.0})]
    rows = campaign_status(spec, tmp_path / "runs")
    assert len(rows) == 3 * 2 * 3
    assert [r["shape"] for r in rows if r["kind"] == "prepare"] == ["u", "u", "z", "z", "bent60", "bent60"]
    assert len({r["run_dir"] for r in rows}) == len(rows)
    for bad, match in (('[{shape = "z"}]', "lw is required"), ('[{shape = "polyline", lw = 0.4, vertices = "0,0;1,0"}]',
                                                             "lw does not apply"), ('["z"]', "each entry")):
        path.write_text(f'name = "s"\nshapes = {bad}\ngammas = [2.0]\n')
        with pytest.raises(InputError, match=match):
            CampaignSpec.from_toml(path)

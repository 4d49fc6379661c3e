"""Upper bounds of the mc inputs: a value outside what the code can compute is a one-line error naming
the parameter and its range, exit status 2, nothing written; the largest allowed value still works."""
import math

import numpy as np
import pytest

from dem import geometry
from dem.cli import main
from dem.cli_args import MAX_SAMPLES, SAMPLES
from dem.errors import InputError
from dem.geometry import ARC_SEGMENTS_RANGE, make_shape, u_particle
from dem.packing import MAX_BOX, MAX_BOX_VOLUME, MAX_COUNT, MAX_SWEEPS, Packing
from dem.sweep import MAX_LW_VALUES, parse_lw


def run_main(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors: one line, exit 2
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.err


def assert_one_line(code, err, *fragments):
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n"), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


# ------------------------------------------------------------------ 1. W and D
@pytest.mark.parametrize("args, fragments", [
    (["--W", "1e300"], ("W must be", "(2 D, 1000 D] = (2, 1000]", "1e+300")),
    (["--W", "1001"], ("W must be", "(2 D, 1000 D]")),
    (["--W", "inf"], ("W must be", "(2 D, 1000 D]")),
    (["--D", "1e300"], ("D must be", "[1e-06, 1000]", "1e+300")),
    (["--D", "1e-300"], ("D must be", "[1e-06, 1000]")),
    (["--D", "1000", "--W", "1e300"], ("W must be", "(2 D, 1000 D] = (2000, 1e+06]")),
])
def test_excluded_volume_lengths_are_bounded(args, fragments, capsys):
    code, err = run_main(["mc", "excluded-volume", "--lw", "0.3", *args], capsys)
    assert_one_line(code, err, *fragments)


def two_right_angle_corners_volume(lw, D, W):
    """Closed form of a u or z (arms l = lw W >= D/2): the tubes pi r^2 (W + 2 l), the two end caps
    4/3 pi r^3, and two right-angle corners r^3 (pi/3 - 4/3) each (outer lune minus inner wedges)."""
    r, l = D / 2, lw * W
    return math.pi * r**2 * (W + 2 * l) + 4 / 3 * math.pi * r**3 + 2 * r**3 * (math.pi / 3 - 4 / 3)


@pytest.mark.parametrize("lw, D, W", [(0.3, 1.0, 1000.0), (0.3, 1000.0, 1e6), (0.3, 1e-6, 14e-6), (1.3, 1000.0, 1e6)])
def test_the_largest_lengths_still_build_the_exact_particle(lw, D, W):
    """At the ends of the D and W ranges the u and the z have their closed-form volume, and the u
    its entangling area (l - D)(w - 2D)."""
    want = two_right_angle_corners_volume(lw, D, W)
    for shape in ("u", "z"):
        assert make_shape(shape, lw=lw, D=D, W=W).volume == pytest.approx(want, rel=1e-12)
    assert u_particle(lw, D=D, W=W).entangling_area() == pytest.approx((lw * W - D) * (W - 2 * D), rel=1e-9)


# ------------------------------------------------------------------ 2. samples
@pytest.mark.parametrize("value", [str(2**63), str(MAX_SAMPLES + 1), "0"])
def test_samples_are_bounded(value, capsys):
    code, err = run_main(["mc", "excluded-volume", "--lw", "0.3", "--samples", value], capsys)
    assert_one_line(code, err, "argument --samples", "must be an integer in [1, 1000000000000]", value)


def test_sweep_samples_are_bounded(tmp_path, capsys):
    code, err = run_main(["mc", "sweep", "--lw", "0.3", "--samples", str(2**63), "--out", str(tmp_path / "o")],
                         capsys)
    assert_one_line(code, err, "argument --samples", "[1, 1000000000000]")
    assert not (tmp_path / "o").exists()


def test_the_largest_sample_count_is_accepted():
    assert SAMPLES(str(MAX_SAMPLES)) == 10**12


# ---------------------------------------------------------------- 3. box sizes
@pytest.mark.parametrize("args, fragments", [
    (["--lx", "1e300"], ("lx must be", "(0 D, 1000 D] = (0, 1000]", "1e+300")),
    (["--ly", "1e300"], ("ly must be", "(0 D, 1000 D]")),
    (["--height", "1e300"], ("height must be", "(0 D, 1000 D]")),
    (["--lx", "nan"], ("lx must be", "(0 D, 1000 D]")),
    (["--lx", "1000", "--ly", "1000"], ("lx * ly * height must be <= 1e+07 D^3",)),
    (["--max-sweeps", str(MAX_SWEEPS + 1)], ("max_sweeps must be an integer in [1, 10000000]",)),
    (["--block", str(MAX_SWEEPS + 1)], ("block must be an integer in [1, 10000000]",)),
    (["--max-fail", str(2**63)], ("max_fail must be an integer in [1, 1000000000]",)),
    (["--particles", str(2**63)], ("particles must be an integer in [1, 1000000000]",)),
])
def test_pack_box_and_counts_are_bounded_and_nothing_is_written(args, fragments, tmp_path, capsys):
    out = tmp_path / "o"
    code, err = run_main(["mc", "pack", "--lw", "0.3", *args, "--out", str(out)], capsys)
    assert_one_line(code, err, *fragments)
    assert not out.exists()


def test_the_largest_box_and_counts_are_accepted():
    shape = u_particle(0.3)
    p = Packing(shape, lx=MAX_BOX, ly=100.0, height=100.0, max_fail=MAX_COUNT, n_cap=MAX_COUNT,
                block=MAX_SWEEPS, max_sweeps=MAX_SWEEPS)
    assert p.lx * p.ly * p.height == MAX_BOX_VOLUME
    # in units of D: the same box for D = 2
    big = Packing(u_particle(0.3, D=2.0, W=28.0), lx=2 * MAX_BOX, ly=200.0, height=200.0)
    assert big.lx == 2000.0
    with pytest.raises(InputError, match=r"lx must be a finite number in \(0 D, 1000 D\] = \(0, 2000\]"):
        Packing(u_particle(0.3, D=2.0, W=28.0), lx=2001.0)


# ------------------------------------------------------------- 4. arc segments
@pytest.mark.parametrize("value", ["100000000", "1001", "1"])
def test_arc_segments_are_bounded(value, capsys):
    code, err = run_main(["mc", "excluded-volume", "--lw", "0.3", "--shape", "c", "--arc-angle", "180",
                          "--arc-segments", value], capsys)
    assert_one_line(code, err, "argument --arc-segments", "must be an integer in [2, 1000]", value)


def test_arc_segments_bound_in_the_library():
    with pytest.raises(InputError, match=r"arc_segments must be an integer in \[2, 1000\], got 100000000"):
        make_shape("c", lw=0.3, arc_angle=180.0, arc_segments=10**8)


def test_the_largest_arc_segments_pass_the_bound(capsys):
    # building a c of 1000 segments takes a minute (every pair of segments is compared), so this
    # checks that 1000 gets past the bound: at the default W its segments are shorter than D, and
    # the next check (self-overlap) refuses it
    assert ARC_SEGMENTS_RANGE == (2, 1000)
    code, err = run_main(["mc", "excluded-volume", "--lw", "0.3", "--shape", "c", "--arc-angle", "180",
                          "--arc-segments", "1000"], capsys)
    assert_one_line(code, err, "overlaps itself", "arc_segments = 1000")
    assert "must be an integer" not in err
    s = make_shape("c", lw=0.3, arc_angle=30.0, arc_segments=20)  # a cheap many-segment arc still builds
    assert s.n_segments == 20 and math.isfinite(s.volume)


# ---------------------------------------------------------- 5. polyline vertices
@pytest.mark.parametrize("vertices, fragments", [
    ("0,0;1e200,0;1e200,10", ("vertices must have coordinates in [-1000, 1000] (units of D)", "1e+200")),
    ("0,0;1000,0;1000,10;1001,20", ("vertices must have coordinates in [-1000, 1000]", "1001 (vertex 3)")),
    ("0,0,0;0,-5000,0;1,1,0", ("vertices must have coordinates in [-1000, 1000]", "-5000 (vertex 1)")),
])
def test_polyline_vertices_are_bounded(vertices, fragments, capsys):
    code, err = run_main(["mc", "excluded-volume", "--shape", "polyline", "--vertices", vertices], capsys)
    assert_one_line(code, err, *fragments)


def test_polyline_vertex_count_is_bounded(capsys):
    vertices = ";".join(f"{float(x)!r},0" for x in np.linspace(-1000.0, 1000.0, geometry.MAX_VERTICES + 1))
    code, err = run_main(["mc", "excluded-volume", "--shape", "polyline", f"--vertices={vertices}"], capsys)
    assert_one_line(code, err, "vertices: a polyline has 2 to 1001 vertices, got 1002")


def test_the_largest_vertices_still_build_a_particle():
    s = make_shape("polyline", vertices="-1000,0;1000,0;1000,10")
    assert math.isfinite(s.volume) and s.volume > 0
    s = make_shape("polyline", vertices="-1000,0;1000,0", D=1000.0)
    assert math.isfinite(s.volume) and s.volume > 0


def test_a_non_finite_derived_volume_is_refused(monkeypatch):
    monkeypatch.setattr(geometry.shapes, "union_volume_and_centroid", lambda segs, D: (math.inf, np.zeros(3)))
    with pytest.raises(InputError, match="volume must be a finite number > 0, got inf"):
        make_shape("polyline", vertices="0,0;10,0;10,5")
    with pytest.raises(InputError, match="volume must be a finite number > 0"):
        u_particle(0.3)
    monkeypatch.setattr(geometry.shapes, "union_volume_and_centroid", lambda segs, D: (0.0, np.zeros(3)))
    with pytest.raises(InputError, match="volume must be a finite number > 0, got 0.0"):
        make_shape("z", lw=0.3)


# ------------------------------------------------------------------ 6. --lw lists
@pytest.mark.parametrize("command, lw, fragments", [
    ("variants", "0:1.3:1e-8", ("--lw START:STOP:STEP must give 1 to 10000 values", "got 13000000")),
    ("sweep", "0:1.3:1e-9", ("--lw START:STOP:STEP must give 1 to 10000 values", "got 130000000")),
    ("sweep", "0:1.3:1e-300", ("--lw START:STOP:STEP must give 1 to 10000 values", "1.3e+300")),
    ("sweep", "0:1:0.0001", ("--lw START:STOP:STEP must give 1 to 10000 values", "got 10001")),
    ("sweep", "0.3,0.3", ("--lw values must be distinct", "0.3 more than once")),
    ("variants", "0.1,0.3,0.1", ("--lw values must be distinct", "0.1 more than once")),
    ("sweep", "0.3,0.3000001", ("--lw values must differ in the first 6 decimals", "0.3 and 0.3000001")),
    ("sweep", "0:0.001:1e-7", ("--lw START:STOP:STEP must give 1 to 10000 values",)),
    ("sweep", "0.1:0.10001:1e-7", ("--lw values must differ in the first 6 decimals",)),
    ("sweep", "0:0.00001:1e-7", ("--lw values must be 0 or in [1e-06, 1.3]",)),
])
def test_lw_lists_are_bounded_and_distinct(command, lw, fragments, tmp_path, capsys):
    out = tmp_path / "o"
    code, err = run_main(["mc", command, "--lw", lw, "--out", str(out)], capsys)
    assert_one_line(code, err, *fragments)
    assert not out.exists()


def test_the_largest_lw_range_is_accepted():
    values = parse_lw("0:0.9999:0.0001")
    assert len(values) == MAX_LW_VALUES == 10_000 and len(set(values)) == len(values)
    assert parse_lw("0.3,0.300001") == [0.3, 0.300001]
    with pytest.raises(InputError, match=r"^lw values must be distinct"):  # the library's own name
        parse_lw("0.3,0.3")


# ------------------------------------------------------------------ 7. empty --out
@pytest.mark.parametrize("command", [["pack", "--lw", "0.3"], ["sweep"], ["variants"]])
def test_an_empty_out_is_an_error(command, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, err = run_main(["mc", *command, "--out", ""], capsys)
    assert_one_line(code, err, "argument --out", "must be a non-empty directory path", "''")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ 8. the smallest l/w
@pytest.mark.parametrize("lw", ["1e-11", "9e-7", "-1e-300"])
def test_a_tiny_nonzero_lw_is_an_error(lw, capsys):
    code, err = run_main(["mc", "excluded-volume", f"--lw={lw}", "--samples", "100"], capsys)
    assert_one_line(code, err, "lw must be 0 or in [1e-06, 1.3]")


def test_the_smallest_nonzero_lw_builds_a_u_at_every_diameter():
    """Arms of 1e-6 w are a u whose volume is the rod's plus its two short arms (the chain tolerance
    scales with D, so a small D still joins the arms to the backbone)."""
    for D, W in ((1.0, 14.0), (1e-6, 14e-6), (1000.0, 1e6)):
        s = u_particle(geometry.LW_MIN_NONZERO, D=D, W=W)
        rod = geometry.spherocylinder_volume(W, D)
        assert len(s.segments) == 3
        assert rod < s.volume < rod * (1 + 1e-5)
    assert parse_lw("0,1e-6") == [0.0, 1e-6]
    with pytest.raises(InputError, match=r"^--lw values must be 0 or in \[1e-06, 1.3\]"):
        parse_lw("0,1e-7", "--lw")


# ------------------------------------------------------------------ 9. replicas
@pytest.mark.parametrize("command, lw, value, fragment", [
    ("sweep", "0.3", "100000000000", "replicas must be an integer in [1, 100000]"),
    ("sweep", "0.3,0.4", "50001", "replicas must be an integer in [1, 50000]"),
    ("variants", "0.3", "1001", "replicas must be an integer in [1, 1000]"),
])
def test_replicas_are_bounded(command, lw, value, fragment, tmp_path, capsys):
    out = tmp_path / "o"
    code, err = run_main(["mc", command, "--lw", lw, "--replicas", value, "--out", str(out)], capsys)
    assert_one_line(code, err, fragment)
    assert not out.exists()


# ------------------------------------------------------------- 10. results kept
def test_pack_never_overwrites_a_finished_packing(tmp_path, capsys):
    out = tmp_path / "p"
    assert run_main(["mc", "pack", "--lw", "0.3", "--particles", "4", "--out", str(out)], capsys)[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code, err = run_main(["mc", "pack", "--lw", "0.5", "--particles", "5", "--seed", "9", "--out", str(out)], capsys)
    assert_one_line(code, err, f"--out {out} already holds a packing (summary.json)")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_task_whose_root_is_a_file_is_bad_input(tmp_path, capsys):
    from campaign_specs import write_spec

    root = tmp_path / "store"
    root.write_text("not a store")
    code, err = run_main(["campaign", "task", str(write_spec(tmp_path)), "--root", str(root), "--index", "0"], capsys)
    assert_one_line(code, err, "--root", "is not a directory")
    assert root.read_text() == "not a store"


def test_a_task_index_outside_the_campaign_makes_no_store(tmp_path, capsys):
    from campaign_specs import write_spec

    root = tmp_path / "store"
    code, err = run_main(["campaign", "task", str(write_spec(tmp_path)), "--root", str(root), "--index", "999"], capsys)
    assert_one_line(code, err, "task index must be in [0, ", "got 999")
    assert not root.exists()

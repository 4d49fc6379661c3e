"""What a user looks at: frames.pvd with the plate (and the tube while it is there) as parts of
the collection, and the before/after renders from one fixed side camera with the plate and a
scale bar in w.  No LIGGGHTS here (a committed dump and synthetic runs)."""
import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from dem.liggghts.collapse import read_collapse
from dem.liggghts.mesh import plate_triangles, tube_triangles, write_stl
from postprocess.vtk import mesh_part, read_frame, write_pvd

from test_collapse_outputs import T0, synthetic_run

DUMP = Path(__file__).parent / "data" / "liggghts_dump" / "column.vtu"


def collection(path: Path) -> dict:
    """{timestep: {part: (name, file)}} of a ParaView collection."""
    out: dict = {}
    for ds in ET.parse(path).getroot().iter("DataSet"):
        out.setdefault(float(ds.get("timestep")), {})[int(ds.get("part"))] = (ds.get("name"), ds.get("file"))
    return out


@pytest.mark.parametrize("removal, parts", [("instant", {"particles", "plate"}), ("lift", {"particles", "plate"}),
                                            ("kept", {"particles", "plate", "tube"})])
def test_frames_pvd_holds_the_whole_scene(tmp_path, removal, parts):
    import meshio

    run = synthetic_run(tmp_path)
    (run / "params.json").write_text(json.dumps({"kind": "collapse", "tube_removal": removal}))
    write_stl(run / "plate.stl", plate_triangles(0.04), "plate")
    write_stl(run / "tube.stl", tube_triangles(0.009, 0.02), "tube")
    for step in (T0, T0 + 1000):
        shutil.copyfile(DUMP, run / "frames" / f"f_{step}.vtu")
    read_collapse(run)
    scene = collection(run / "frames.pvd")
    assert len(scene) == 2
    for t, by_part in scene.items():
        assert {name for name, _ in by_part.values()} == parts and sorted(by_part) == list(range(len(parts)))
        for name, file in by_part.values():
            assert (run / file).exists(), file
    plate = meshio.read(run / "plate.vtu")
    assert len(plate.cells_dict["triangle"]) == 2 and np.allclose(plate.points[:, 2], 0)
    assert np.isclose(np.abs(plate.points[:, 0]).max(), 0.04)
    if "tube" in parts:
        assert len(meshio.read(run / "tube.vtu").cells_dict["triangle"]) == 128


def test_a_collection_without_parts_is_as_before(tmp_path):
    (tmp_path / "frames").mkdir()
    shutil.copyfile(DUMP, tmp_path / "frames" / "f_2000.vtu")
    write_pvd(tmp_path / "frames.pvd", sorted((tmp_path / "frames").glob("*.vtu")), 1000, 1e-3)
    assert '<DataSet timestep="1" part="0" file="frames/f_2000.vtu"/>' in (tmp_path / "frames.pvd").read_text()
    (tmp_path / "bad.stl").write_text("solid nothing\nendsolid\n")
    from postprocess.vtk import DumpError

    with pytest.raises(DumpError, match="not an ASCII STL"):
        mesh_part(tmp_path / "bad.stl")


def test_before_and_after_share_one_side_camera_with_the_plate_and_a_scale_bar(tmp_path):
    import matplotlib.image as mpimg

    from postprocess.figures import PLATE_COLOUR, render_columns, side_view

    import meshio

    before = read_frame(DUMP)
    # a "pile": the same spheres, lower and spread
    mesh = meshio.read(DUMP)
    mesh.points = mesh.points * [1.6, 1.6, 0.5]
    pile = tmp_path / "pile.vtu"
    meshio.write(pile, mesh)
    spread = read_frame(pile)
    view = side_view([before, spread], (800, 600), plate_half_width=0.04)
    alone = side_view([before], (800, 600), plate_half_width=0.04)
    assert view["half_width"] > alone["half_width"]  # framed for the widest of them
    assert view["bottom"] < 0 and view["half_width"] == pytest.approx(view["half_height"] * 800 / 600)
    w = 0.0117
    outs = render_columns([(DUMP, tmp_path / "before.png", "prepared"), (pile, tmp_path / "after.png", "end")],
                          w=w, plate_half_width=0.04)
    images = [mpimg.imread(p)[..., :3] for p in outs]
    assert all(p.stat().st_size > 5000 for p in outs) and images[0].shape == (600, 800, 3)
    # one camera: the plate and the scale bar are where they were, the spheres are not
    plates = [np.flatnonzero(np.all(np.abs(im - PLATE_COLOUR) < 0.02, axis=2).mean(axis=1) > 0.5) for im in images]
    assert len(plates[0]) >= 5 and np.array_equal(plates[0], plates[1])
    assert not np.array_equal(images[0][60:], images[1][60:])
    for im in images:  # every sphere inside the frame: the side columns are background
        assert np.all(im[60:plates[0].min(), :3] > 0.98) and np.all(im[60:plates[0].min(), -3:] > 0.98)
    img = images[0]
    rows = plates[0]  # the plate: a grey band across the image
    black = img.max(axis=2) < 0.15
    bar_rows = np.flatnonzero(black.sum(axis=1) > 20)
    bar_rows = bar_rows[bar_rows > 60]  # not the title
    assert len(bar_rows) and bar_rows.min() > rows.max()  # the scale bar, below the plate
    # the bar is n w long in the image's own scale: the longest run of black pixels in its row
    row = black[bar_rows[len(bar_rows) // 2]].astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, row, 0]))
    longest = max(b - a for a, b in zip(edges[::2], edges[1::2]))
    length = longest * 2 * view["half_width"] / 800
    # the longest 1, 2 or 5 x 10^k w that fits in a third of the view (1 pixel of rounding each end)
    span = 2 * view["half_width"] / 3 / w
    n = max(m * 10.0 ** k for k in range(-2, 4) for m in (1, 2, 5) if m * 10.0 ** k <= span)
    assert length == pytest.approx(n * w, abs=2 * 2 * view["half_width"] / 800)


def test_a_render_without_a_display_prints_no_x_server_warning(tmp_path):
    """On a machine without a screen the render goes off-screen without VTK's "bad X server connection"
    (a fresh process, since VTK picks its window class once per process)."""
    import os
    import subprocess
    import sys

    from postprocess.offscreen import headless_window

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")}
    out = tmp_path / "column.png"
    code = (f"from postprocess.figures import render_column; render_column({str(DUMP)!r}, {str(out)!r}, w=0.0117)")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.stat().st_size > 5000
    if headless_window() is None:
        pytest.skip("neither libEGL nor libOSMesa on this machine: VTK's X window is the only one")
    assert "bad X server" not in proc.stderr and "DISPLAY=" not in proc.stderr, proc.stderr[-2000:]

"""The one PNG writer of the project (postprocess.figures.save_png)."""
import pytest

from postprocess.figures import pyplot, save_png


def _figure():
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.plot([0, 1, 2], [1, 0.5, 0.3], "o-")
    return fig


def test_the_same_figure_gives_the_same_bytes_and_is_closed(tmp_path):
    plt = pyplot()
    a = save_png(_figure(), tmp_path / "sub" / "a.png", dpi=80)
    b = save_png(_figure(), tmp_path / "sub" / "b.png", dpi=80)
    assert a.read_bytes() == b.read_bytes() and a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"Matplotlib" not in a.read_bytes()
    assert plt.get_fignums() == []
    assert sorted(p.name for p in (tmp_path / "sub").iterdir()) == ["a.png", "b.png"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "f.png"
    path.write_bytes(b"old")
    fig = _figure()
    with pytest.raises(ValueError):
        save_png(fig, path, dpi=-5)
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
    assert pyplot().get_fignums() == []  # closed all the same

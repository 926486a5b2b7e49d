"""`wildwalk show` writes a readable picture for any location and context, and names a bad one."""

import imageio.v3 as iio

from wildwalk.cli import main


def test_show_writes_png(tmp_path):
    out = tmp_path / "court.png"
    assert main(["show", "--context", "extra-wall", "--location", "home", "--seed", "2", "--out", str(out)]) == 0
    image = iio.imread(out)
    assert image.ndim == 3 and image.shape[1] > image.shape[0] > 300  # two panels side by side
    assert image[..., :3].std() > 10


def test_show_bad_context_is_a_clear_error(tmp_path, capsys):
    assert main(["show", "--context", "moon", "--out", str(tmp_path / "x.png")]) == 2
    assert "context" in capsys.readouterr().err

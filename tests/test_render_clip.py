"""`render`: a recorded trial as a clip, offscreen on the CPU; one frame per shown policy step,
and the frames change as the nut turns."""

import json
from pathlib import Path

import numpy as np
import pytest

from warp_nutbolt.cli.main import main
from warp_nutbolt.viewer.render_clip import clip_frames

EPISODE = Path(__file__).parents[1] / "tests/data/episode-rt-ir-range-seed5.npz"
"""A committed 35 s policy trial (701 recorded frames; the nut turns from -0.17 to +3.3)."""


def test_clip_frames_take_every_nth_and_the_last():
    assert clip_frames(701, 100) == [0, 100, 200, 300, 400, 500, 600, 700]
    assert clip_frames(10, 4) == [0, 4, 8, 9]


def _gif_frames(path: Path) -> list[np.ndarray]:
    from PIL import Image, ImageSequence

    return [np.asarray(f.convert("RGB"), dtype=np.int16) for f in ImageSequence.Iterator(Image.open(path))]


def test_a_gif_has_one_frame_per_shown_step_and_changes_as_the_nut_turns(tmp_path, capsys):
    out = tmp_path / "clip.gif"
    assert main(["render", str(EPISODE), "--trial", "0", "--out", str(out), "--every", "100", "--width", "160", "--height", "120"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["frames"] == 8
    frames = _gif_frames(out)
    assert len(frames) == 8 and frames[0].shape == (120, 160, 3)
    # Below the text line: the scene itself moves between every pair of shown steps.
    changes = [np.abs(a[16:] - b[16:]).mean() for a, b in zip(frames, frames[1:])]
    assert min(changes) > 0.05, changes
    assert frames[0][16:].std() > 5  # not a blank image


def test_an_mp4_holds_the_same_frames(tmp_path, capsys):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "clip.mp4"
    assert main(["render", str(EPISODE), "--out", str(out), "--every", "350", "--width", "160", "--height", "128"]) == 0
    with imageio.get_reader(out) as reader:
        assert sum(1 for _ in reader) == 3


@pytest.mark.parametrize("argv, says", [(["--trial", "5", "--out", "c.gif"], "holds trials 0-0"), (["--out", "c.avi"], "a .gif or an .mp4")])
def test_a_missing_trial_or_format_exits_2(tmp_path, capsys, argv, says):
    argv = [str(tmp_path / a) if a.startswith("c.") else a for a in argv]
    with pytest.raises(SystemExit) as info:
        main(["render", str(EPISODE), *argv])
    err = capsys.readouterr().err
    assert info.value.code == 2 and says in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())

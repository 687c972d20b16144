"""``uavform animate``: frame times, the GIF written, MP4 through ffmpeg, and bad arguments."""

from __future__ import annotations

from pathlib import Path

import matplotlib as mpl
import numpy as np
import pytest
from PIL import Image

import uavform.figures.animate as animate_module
from uavform import load_run
from uavform.cli.main import main
from uavform.figures.animate import animation_times, find_ffmpeg, write_animation


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 2-s paper run (200 samples of 0.01 s), without figures or page."""
    out = tmp_path_factory.mktemp("anim") / "r"
    args = ["run", "paper", "--out", str(out), "--no-figures", "--no-replay"]
    assert main([*args, "--set", "simulation.duration=2.0"]) == 0
    return out


def test_frame_times_step_by_speed_over_fps_and_end_on_the_last_sample() -> None:
    t = np.arange(201) * 0.01  # 2 s
    assert animation_times(t, fps=5, speed=1.0) == pytest.approx(np.arange(11) * 0.2)
    odd = animation_times(np.arange(206) * 0.01, fps=5, speed=1.0)  # 2.05 s
    assert len(odd) == 12 and odd[-1] == pytest.approx(2.05) and odd[-2] == pytest.approx(2.0)
    assert animation_times(t, fps=10, speed=4.0) == pytest.approx([0, 0.4, 0.8, 1.2, 1.6, 2.0])
    with pytest.raises(ValueError, match="fps"):
        animation_times(t, fps=0, speed=1.0)


def _frames(path: Path) -> tuple[int, tuple[int, int]]:
    with Image.open(path) as im:
        return im.n_frames, im.size


def test_gif_has_one_frame_per_time_at_the_figure_size(run_dir: Path) -> None:
    assert main(["animate", str(run_dir), "--fps", "5", "--speed", "1"]) == 0
    assert _frames(run_dir / "animation_top.gif") == (11, (960, 600))  # 9.6 × 6 in at 100 dpi
    out = run_dir / "a3d.gif"
    assert main(["animate", str(run_dir), "--view", "3d", "--fps", "4", "--dpi", "50",
                 "--out", str(out), "--whole"]) == 0  # fmt: skip
    assert _frames(out) == (5, (480, 360))


def test_frames_differ_as_the_formation_moves(run_dir: Path) -> None:
    out = run_dir / "moves.gif"
    write_animation(load_run(run_dir), out, fps=2, speed=1.0)
    with Image.open(out) as im:
        first = np.asarray(im.convert("RGB"), dtype=np.int16)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), dtype=np.int16)
    assert (np.abs(first - last).sum(axis=-1) > 60).mean() > 0.001  # UAVs, trails and text moved


def test_progress_is_reported_per_frame(run_dir: Path) -> None:
    calls: list[tuple[int, int]] = []
    write_animation(load_run(run_dir), run_dir / "p.gif", fps=2, speed=2.0,
                    progress=lambda d, n: calls.append((d, n)))  # fmt: skip
    assert calls == [(1, 3), (2, 3), (3, 3)]


@pytest.mark.skipif(find_ffmpeg() is None, reason="no ffmpeg (install the [video] extra)")
def test_mp4_through_ffmpeg(run_dir: Path) -> None:
    import imageio_ffmpeg

    before = mpl.rcParams["animation.ffmpeg_path"]
    out = run_dir / "clip.mp4"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "5", "--speed", "1"]) == 0
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 11
    assert mpl.rcParams["animation.ffmpeg_path"] == before  # nothing global was changed


def test_mp4_without_ffmpeg_says_how_to_get_it(
    run_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(animate_module, "find_ffmpeg", lambda: None)
    assert main(["animate", str(run_dir), "--format", "mp4"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: MP4 needs ffmpeg") and "uavform[video]" in err
    assert not (run_dir / "animation_top.mp4").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--format", "avi"], "Invalid value for '--format'"),
        (["--view", "side"], "Invalid value for '--view'"),
        (["--fps", "0"], "Invalid value for '--fps'"),
        (["--fps", "many"], "Invalid value for '--fps'"),
        (["--speed", "0"], "Invalid value for '--speed'"),
        (["--out", "clip.png"], "'clip.png' must end in .gif or .mp4"),
        (["--format", "mp4", "--out", "clip.gif"], "'clip.gif' must end in .mp4"),
        (["--frames", "3"], "No such option '--frames'"),
    ],
    ids=["format", "view", "fps-zero", "fps-word", "speed-zero", "suffix", "mismatch", "unknown"],
)
def test_bad_arguments_are_usage_errors(
    run_dir: Path, args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["animate", str(run_dir), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert "Usage: uavform animate" in err


def test_not_a_run_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["animate", str(tmp_path)]) == 2
    assert "not a uavform run" in capsys.readouterr().err


def test_the_command_line_offers_the_formats_and_views_of_the_module() -> None:
    from uavform.cli import main as cli
    from uavform.figures import animate

    assert cli.ANIMATION_FORMATS == animate.FORMATS
    assert cli.ANIMATION_VIEWS == animate.VIEWS

"""`formflight animate`: MP4 with ffmpeg, else GIF, frames sampled evenly, bad names refused."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from formflight.errors import FormflightError
from formflight.result import SimResult
from formflight.viz.animate import animate_result, frame_indices
from tests.cli.test_cli import ff


def test_gif_has_one_frame_per_sampled_instant(formation_result: SimResult, tmp_path: Path) -> None:
    path = animate_result(formation_result, tmp_path / "run.gif", fps=10, max_frames=6)
    assert path.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(path) as gif:
        assert gif.n_frames == 6
        assert gif.info["duration"] == 100  # ms per frame at 10 fps
    assert not list(tmp_path.glob(".*tmp*"))  # written through a temporary name, renamed


def test_frames_spread_evenly_from_first_to_last_sample() -> None:
    idx = frame_indices(251, max_frames=6)
    np.testing.assert_array_equal(idx, [0, 50, 100, 150, 200, 250])
    np.testing.assert_array_equal(frame_indices(3, max_frames=100), [0, 1, 2])


@pytest.mark.parametrize("name", ["run.avi", "run"])
def test_other_formats_are_refused(formation_result: SimResult, tmp_path: Path, name: str) -> None:
    with pytest.raises(FormflightError, match="mp4 or .gif"):
        animate_result(formation_result, tmp_path / name)


# --- `formflight animate` through the command line, with and without ffmpeg on the PATH ---

# Frames per second and most frames asked of the command: few, so the tests stay quick.
FPS, FRAMES = 10, 6


def _env(path_dir: Path) -> dict[str, str]:
    """This environment with ``path_dir`` as the whole PATH (the interpreter is named in full)."""
    return os.environ | {"PATH": str(path_dir)}


def _bin_with(tmp_path: Path, *tools: str) -> Path:
    """A folder holding links to ``tools`` only: a PATH with them and nothing else."""
    folder = tmp_path / "bin"
    folder.mkdir()
    for tool in tools:
        found = shutil.which(tool)
        assert found is not None, tool
        (folder / tool).symlink_to(found)
    return folder


def _copy(saved_result: Path, tmp_path: Path) -> Path:
    """The shared result file copied here, so the default output lands in this test's folder."""
    return Path(shutil.copy(saved_result, tmp_path / "result.nc"))


# Boxes of an MP4 (ISO base media file) that hold other boxes, down to the sample table.
MP4_CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl"}


def _mp4_boxes(
    data: bytes, start: int = 0, end: int | None = None
) -> Iterator[tuple[bytes, bytes]]:
    """(type, body) of every box, depth first (ISO/IEC 14496-12: size, type, body)."""
    end = len(data) if end is None else end
    at = start
    while at + 8 <= end:
        size, kind = struct.unpack(">I4s", data[at : at + 8])
        head = 8
        if size == 1:  # a 64-bit size follows the type
            (size,) = struct.unpack(">Q", data[at + 8 : at + 16])
            head = 16
        elif size == 0:  # the box runs to the end of the file
            size = end - at
        assert size >= head, "a malformed MP4 box"
        yield kind, data[at + head : at + size]
        if kind in MP4_CONTAINERS:
            yield from _mp4_boxes(data, at + head, at + size)
        at += size


def _mp4_video_track(path: Path) -> tuple[int, float]:
    """Samples (frames) and duration [s] of the file's one video track, from its header boxes."""
    found: dict[bytes, list] = {b"hdlr": [], b"mdhd": [], b"stsz": []}
    for kind, body in _mp4_boxes(path.read_bytes()):
        if kind == b"hdlr":  # handler: version/flags, pre-defined, then the track kind
            found[kind].append(body[8:12])
        elif kind == b"mdhd":  # media header: timescale [1/s] and duration [timescale units]
            layout, at = (">IQ", 20) if body[0] == 1 else (">II", 12)
            scale, duration = struct.unpack(layout, body[at : at + struct.calcsize(layout)])
            found[kind].append(duration / scale)
        elif kind == b"stsz":  # sample sizes: version/flags, common size, sample count
            found[kind].append(struct.unpack(">I", body[8:12])[0])
    assert found[b"hdlr"] == [b"vide"], found  # one track, a video one
    return found[b"stsz"][0], found[b"mdhd"][0]


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed here")
def test_with_ffmpeg_the_default_is_an_mp4_of_the_sampled_frames(
    formation_result: SimResult, saved_result: Path, tmp_path: Path
) -> None:
    result_file = _copy(saved_result, tmp_path)
    env = _env(_bin_with(tmp_path, "ffmpeg"))
    res = ff("animate", str(result_file), "--fps", str(FPS), "--frames", str(FRAMES), env=env)
    assert res.returncode == 0, res.stderr
    movie = tmp_path / "result.mp4"  # docs/report.md: .mp4 next to the file when ffmpeg is there
    assert res.stdout == f"{movie}\n"
    # The run logs 251 samples (2.5 s at dt_log = 0.01 s), more than FRAMES: FRAMES frames,
    # played at FPS, so FRAMES / FPS seconds long.
    assert len(formation_result.time) == 251
    frames, duration = FRAMES, FRAMES / FPS
    assert _mp4_video_track(movie) == (frames, pytest.approx(duration))
    ffprobe = shutil.which("ffprobe")
    if ffprobe is not None:  # and the same read back by ffmpeg's own prober, decoding every frame
        probe = subprocess.run(
            [ffprobe, "-v", "error", "-count_frames", "-select_streams", "v:0", "-of", "json",
             "-show_entries", "stream=nb_read_frames,r_frame_rate,duration", str(movie)],
            capture_output=True, text=True, timeout=60, check=True,
        )  # fmt: skip
        (stream,) = json.loads(probe.stdout)["streams"]
        assert int(stream["nb_read_frames"]) == frames
        assert stream["r_frame_rate"] == f"{FPS}/1"
        assert float(stream["duration"]) == pytest.approx(duration)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "result.mp4", "result.nc"]


def test_without_ffmpeg_the_default_is_a_gif_of_the_sampled_frames(
    saved_result: Path, tmp_path: Path
) -> None:
    result_file = _copy(saved_result, tmp_path)
    env = _env(_bin_with(tmp_path))  # an empty PATH: no ffmpeg
    res = ff("animate", str(result_file), "--fps", str(FPS), "--frames", str(FRAMES), env=env)
    assert res.returncode == 0, res.stderr
    gif = tmp_path / "result.gif"  # docs/report.md: "(or .gif without ffmpeg)"
    assert res.stdout == f"{gif}\n"
    with Image.open(gif) as img:
        assert img.format == "GIF"
        assert img.n_frames == FRAMES  # 251 samples, FRAMES of them drawn
        assert img.info["duration"] == 1000 // FPS  # ms per frame
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "result.gif", "result.nc"]


def test_without_ffmpeg_an_mp4_asked_for_is_one_line_and_exit_2(
    saved_result: Path, tmp_path: Path
) -> None:
    result_file = _copy(saved_result, tmp_path)
    movie = tmp_path / "run.mp4"
    env = _env(_bin_with(tmp_path))
    res = ff("animate", str(result_file), "--out", str(movie), env=env)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    (line,) = res.stderr.splitlines()
    assert str(movie) in line and "needs ffmpeg" in line and ".gif" in line  # and what to do
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "result.nc"]  # nothing written

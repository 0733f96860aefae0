"""`formflight animate`: a GIF without ffmpeg, frames sampled evenly, bad names refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from formflight.errors import FormflightError
from formflight.simulation.result import SimResult
from formflight.viz.animate import animate_result, frame_indices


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

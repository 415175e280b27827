"""Both trackers' input checks (core.tracks.inputs.run_inputs) on a real three-image sequence."""

import cv2
import numpy as np
import pytest

from core.errors import VidmocapError
from core.io.formats import Markers
from core.body import JOINT_INDEX
from core.tracks.inputs import run_inputs
from core.io.video import open_video


@pytest.fixture
def source(tmp_path):
    for i in range(1, 4):
        cv2.imwrite(str(tmp_path / f"{i:05d}.png"), np.full((40, 60, 3), 30 * i, np.uint8))
    return open_video(str(tmp_path))


def test_keys_inside_the_range_by_index_and_the_first_frame_applied(source, rng):
    xy = rng.uniform(5, 35, (16, 2))
    markers = Markers(image_size=(60, 40), frame=1, xy=xy)
    keys = {1: {"wrist_l": (10.0, 11.0)}, 3: {"knee_r": (1.0, 2.0)}, 9: {"neck": (0.0, 0.0)}}
    first, last, keyed, start = run_inputs(source, markers, keyframes=keys)
    assert (first, last) == (1, 3)
    assert sorted(keyed) == [1, 3]
    np.testing.assert_array_equal(keyed[3][JOINT_INDEX["knee_r"]], [1.0, 2.0])
    np.testing.assert_array_equal(start[JOINT_INDEX["wrist_l"]], [10.0, 11.0])
    np.testing.assert_array_equal(np.delete(start, JOINT_INDEX["wrist_l"], 0),
                                  np.delete(xy, JOINT_INDEX["wrist_l"], 0))
    assert markers.xy is xy and xy[JOINT_INDEX["wrist_l"]][0] != 10.0  # the markers untouched


@pytest.mark.parametrize("markers, keys, message", [
    (Markers(image_size=(60, 40), frame=2, xy=np.zeros((16, 2))), None, "starts on frame 1"),
    (Markers(image_size=(64, 40), frame=1, xy=np.zeros((16, 2))), None, "64x40 image"),
    (Markers(image_size=(60, 40), frame=1, xy=np.zeros((16, 2))), {2: {"nose": (1, 1)}},
     "keyframe 2: unknown joint 'nose'"),
])
def test_bad_inputs_are_named(source, markers, keys, message):
    with pytest.raises(VidmocapError, match=message):
        run_inputs(source, markers, first=1, keyframes=keys)

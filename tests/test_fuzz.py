"""Fuzzing every reader and the command line's options with Hypothesis: 1,000 generated documents
per format (markers, keyframes, tracks.json, skeleton.json, the bone-mapping preset) and 1,000
generated command lines per command. Each either reads as a well-formed result or fails with one
VidmocapError line naming the file; nothing is ever written and nothing else is ever raised.

Documents are valid ones with up to three changes anywhere (a value replaced by one of the wrong
types, shapes or numbers readers trip on, a key or element removed or added), so most are wrong
in one or a few places, the way a hand-edited file goes wrong; others are cut-off JSON or bytes
that are not JSON at all. The runs are derandomized: the same documents on every machine.
"""

import contextlib
import copy
import io
import json
import math
import os
import random
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.cli import main as cli
from core.io import formats
from core.retarget import bone_mapping
from core.errors import VidmocapError
from core.body import JOINTS

FUZZ = settings(max_examples=1000, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])

SIZE = (64, 48)

# Values put in place of a field: the JSON values that break readers (wrong types, shapes and
# numbers), and any number or short string.
ODD_VALUES = [None, True, False, 0, -1, 1, 2, 0.5, -0.0, 10**30, 10**400, 1e308, math.nan,
              math.inf, -math.inf, "", "1", "x", [], {}, [[]], [None], [1], [1, 2], [1, 2, 3], [[1, 2]],
              ["1", "2"], [math.nan, 1], [1, [2]], {"x": 1}, {"xy": []}, {"": None}]
KEYS = JOINTS + ("tail", "", "frame", "frames", "joints", "xy", "confidence", "image_size",
                 "camera", "focal_px", "mapping", "version", "pelvis")


def _odd_value(rnd):
    """A value to put in place of a field: a copy of one of ODD_VALUES, or a random number or
    string."""
    kind = rnd.randrange(6)
    if kind == 0:
        return rnd.randint(-10**9, 10**9)
    if kind == 1:
        return rnd.uniform(-1e6, 1e6)
    if kind == 2:
        return "".join(rnd.choice(string.printable) for _ in range(rnd.randrange(5)))
    return copy.deepcopy(rnd.choice(ODD_VALUES))


def _positions(doc, at=()):
    """Every position in a JSON document, as key paths from the root."""
    yield at
    items = (doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list)
             else ())
    for key, value in items:
        yield from _positions(value, at + (key,))


def _mutated(doc, rnd):
    """``doc`` with one change at a random position: replaced by an odd value, removed, or
    given a new key or element."""
    at = rnd.choice(list(_positions(doc)))
    action = rnd.choice(["replace", "replace", "remove", "add"])
    if not at:
        return _odd_value(rnd) if action != "add" or not isinstance(doc, dict) else \
            dict(doc, **{rnd.choice(KEYS): _odd_value(rnd)})
    parent = doc
    for key in at[:-1]:
        parent = parent[key]
    key = at[-1]
    if action == "replace":
        parent[key] = _odd_value(rnd)
    elif action == "remove":
        del parent[key]
    elif isinstance(parent[key], dict):
        parent[key][rnd.choice(KEYS)] = _odd_value(rnd)
    elif isinstance(parent[key], list):
        parent[key].append(_odd_value(rnd))
    else:
        parent[key] = [parent[key], _odd_value(rnd)]
    return doc


@st.composite
def documents(draw, valid_docs):
    """A valid document with up to three random changes, as JSON text; that text cut off; or
    bytes that are not JSON at all. Hypothesis draws the document, the kind and a seed; the
    seed's random.Random makes the changes (cheaper than a draw per change)."""
    kind = draw(st.integers(0, 5))
    if kind == 5:
        return draw(st.binary(max_size=40))
    rnd = random.Random(draw(st.integers(0, 2**32 - 1)))
    doc = copy.deepcopy(draw(st.sampled_from(valid_docs)))
    for _ in range(rnd.choice([0, 1, 1, 1, 2, 2, 3])):
        doc = _mutated(doc, rnd)
    text = json.dumps(doc).encode()
    return text[:rnd.randrange(len(text))] if kind == 4 else text


def _points(rng, n=None):
    shape = (16, 2) if n is None else (n, 2)
    return np.round(rng.uniform(0, SIZE[1] - 1, shape), 2).tolist()


def _valid_docs():
    """A few valid documents of every format (their frame counts 1 to 3)."""
    rng = np.random.default_rng(14)
    markers = {"image_size": list(SIZE), "frame": 1,
               "joints": dict(zip(JOINTS, _points(rng)))}
    keyframes = [dict(markers, frame=4, joints={"wrist_l": [3.0, 4.0]}),
                 [dict(markers, frame=2, joints={"knee_r": [5.0, 6.0], "neck": [1.0, 2.0]}),
                  dict(markers, frame=3)],
                 {"image_size": list(SIZE),
                  "keyframes": [{"frame": 5, "joints": {"head_top": [7.0, 8.0]}}]}]
    tracks, skeletons = [], []
    for n in (1, 2, 3):
        tracks.append({"image_size": list(SIZE), "fps": 30.0, "frames": list(range(1, n + 1)),
                       "joints": {name: {"xy": _points(rng, n),
                                         "confidence": np.round(rng.uniform(0, 1, n), 3).tolist()}
                                  for name in JOINTS}})
        skeletons.append({"frames": list(range(1, n + 1)), "units": "m",
                          "camera": {"focal_px": 900.0, "principal_point": [31.5, 23.5]},
                          "joints": {name: np.round(rng.uniform(-1, 3, (n, 3)), 3).tolist()
                                     for name in JOINTS}})
    preset = {"format": bone_mapping.PRESET_FORMAT, "version": bone_mapping.PRESET_VERSION,
              "mapping": {slot: f"bone_{k}" for k, slot in enumerate(bone_mapping.SLOTS)}}
    return {"markers": [markers], "keyframes": keyframes, "tracks": tracks,
            "skeleton": skeletons, "preset": [preset, dict(preset, mapping={"pelvis": "hips"})]}


VALID = _valid_docs()


class Outcomes:
    """Counts of the fuzz run's results: read well, or refused with one VidmocapError line."""

    def __init__(self):
        self.read = 0
        self.refused = 0


def fuzz_reader(folder, reader, docs, check_result):
    """Run ``reader(path)`` on 1,000 generated documents in ``folder``; returns Outcomes."""
    path = os.path.join(folder, "doc.json")
    outcomes = Outcomes()

    @FUZZ
    @given(docs)
    def one(data):
        with open(path, "wb") as f:
            f.write(data)
        try:
            result = reader(path)
        except VidmocapError as err:
            message = str(err)
            assert message.startswith(path) and "\n" not in message, message
            outcomes.refused += 1
        else:
            check_result(result)
            outcomes.read += 1
        assert os.listdir(folder) == ["doc.json"]

    one()
    assert outcomes.read + outcomes.refused >= 1000
    assert outcomes.refused >= 500, vars(outcomes)  # the generated documents are mostly wrong
    return outcomes


def _finite(array):
    return np.isfinite(np.asarray(array, dtype=np.float64)).all()


def _check_markers(markers):
    assert markers.xy.shape == (16, 2) and _finite(markers.xy) and markers.frame >= 1


def _check_keyframes(keyframes):
    for frame, joints in keyframes.items():
        assert isinstance(frame, int) and frame >= 1 and set(joints) <= set(JOINTS)
        assert all(len(p) == 2 and _finite(p) for p in joints.values())


def _check_tracks(tracks):
    n = tracks.frames.size
    assert n >= 1 and tracks.frames.dtype == np.int64 and (tracks.frames >= 1).all()
    assert (np.diff(tracks.frames) > 0).all()
    assert tracks.xy.shape == (n, 16, 2) and tracks.confidence.shape == (n, 16)
    assert ((tracks.confidence >= 0) & (tracks.confidence <= 1)).all()
    assert math.isfinite(tracks.fps) and tracks.fps > 0


def _check_skeleton(skeleton):
    n = skeleton.frames.size
    assert skeleton.xyz.shape == (n, 16, 3) and _finite(skeleton.xyz)
    assert math.isfinite(skeleton.focal_px) and skeleton.focal_px > 0
    assert skeleton.principal_point.shape == (2,) and _finite(skeleton.principal_point)


def _check_preset(mapping):
    assert set(mapping) == set(bone_mapping.SLOTS)
    assert all(isinstance(bone, str) for bone in mapping.values())


@pytest.mark.parametrize("reader, docs, check", [
    (formats.read_markers, documents(VALID["markers"]), _check_markers),
    (formats.read_keyframes, documents(VALID["keyframes"]), _check_keyframes),
    (formats.read_tracks, documents(VALID["tracks"]), _check_tracks),
    (formats.read_skeleton, documents(VALID["skeleton"]), _check_skeleton),
    (bone_mapping.load_preset, documents(VALID["preset"]), _check_preset),
], ids=["markers", "keyframes", "tracks", "skeleton", "bone-map-preset"])
def test_fuzzed_documents_read_well_or_fail_in_one_line(tmp_path, reader, docs, check):
    fuzz_reader(str(tmp_path), reader, docs, check)


# --- the command line --------------------------------------------------------------------------

safe_names = st.text(string.ascii_letters + string.digits + "_.-", min_size=1, max_size=8).filter(
    lambda s: s not in (".", ".."))
option_numbers = st.one_of(st.integers().map(str), st.floats().map(str),
                           st.sampled_from(["nan", "inf", "-inf", "1e400", "x", "", "35", "1.75",
                                            "0"]))
frame_ranges = st.one_of(st.sampled_from(["1:5", "0:3", "5:3", ":", "1:", ":4", "-2:3", "a:b",
                                          "3", "", "1:1", "2:9", "1::2"]),
                         st.text(string.digits + ":- x", max_size=6))


def _cli_options(sandbox):
    """(option, value strategy) pairs over every command; paths all inside ``sandbox``."""
    inside = safe_names.map(lambda name: os.path.join(sandbox, name))
    paths = st.one_of(inside, st.sampled_from([
        os.path.join(sandbox, "blocker", "x.json"),   # a file where a folder should be
        os.path.join(sandbox, "blocker"),              # an existing file
        sandbox,                                       # an existing folder
        os.path.join(sandbox, "garbage.mp4"), os.path.join(sandbox, "empty.mp4"),
        "/proc/nope/x.json", ""]))
    return {
        "--markers": paths, "--out": paths, "--out-dir": paths, "--keyframes": paths,
        "--bvh": paths, "--frames": st.one_of(frame_ranges, option_numbers),
        "--focal-mm": option_numbers, "--sensor-mm": option_numbers,
        "--focal-px": option_numbers, "--height": option_numbers,
        "--nope": option_numbers, "--frame": frame_ranges,
    }, paths


@st.composite
def command_lines(draw, sandbox):
    options, paths = _cli_options(sandbox)
    command = draw(st.sampled_from(["track", "solve", "run", "demo", "nope"]))
    argv = [command]
    if command != "demo" and draw(st.integers(0, 9)):
        # the clip or tracks.json: never a readable input, so no run ever gets to real work
        argv.append(draw(paths))
    names = draw(st.lists(st.sampled_from(sorted(options)), max_size=6))
    for name in names:
        argv.append(name)
        if draw(st.integers(0, 9)):
            argv.append(draw(options[name]))
    if command == "demo":
        # the demo's only input is its folder: the last one given (argparse's rule) can never
        # be made, so no demo ever gets to real work
        argv += ["--out-dir", os.path.join(sandbox, "blocker", draw(safe_names))]
    return argv


def test_fuzzed_command_lines_exit_2_with_one_line_and_write_nothing(tmp_path, monkeypatch):
    # one parser for all the runs (building argparse's parser is most of a failing run's time)
    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    sandbox = str(tmp_path)
    (tmp_path / "blocker").write_text("a file")
    (tmp_path / "garbage.mp4").write_bytes(b"not a movie at all")
    (tmp_path / "empty.mp4").write_bytes(b"")
    before = sorted(os.listdir(sandbox))
    seen = set()

    @FUZZ
    @given(command_lines(sandbox))
    def one(argv):
        err, out = io.StringIO(), io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = cli.main(argv)
            except SystemExit as stop:  # argparse's own errors exit from parse_args
                code = stop.code
        lines = err.getvalue().strip().splitlines()
        assert code == 2, (argv, code, lines)
        assert len(lines) == 1 and lines[0].startswith("vidmocap: error: "), (argv, lines)
        assert out.getvalue() == ""
        assert sorted(os.listdir(sandbox)) == before, argv
        seen.add(argv[0])

    one()
    assert seen == {"track", "solve", "run", "demo", "nope"}

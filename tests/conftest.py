"""Shared fixtures: paths, and skips for what a machine may lack (bpy, the Blender binary)."""

import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


@pytest.fixture
def rng():
    """A seeded generator: every test's random data is the same on every run."""
    import numpy as np
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def landmark_model():
    """The landmark model, loaded once (core.tracks.landmarks.LandmarkModel): fetched if need be,
    and the test skipped only where it cannot be fetched."""
    from core.errors import VidmocapError
    from core.tracks.landmarks import LandmarkModel
    from core.tracks.landmarks import model

    try:
        return LandmarkModel(model.fetch_model())
    except VidmocapError as err:
        pytest.skip(f"the landmark model cannot be fetched here: {err}")


@pytest.fixture
def repo_root():
    return REPO


@pytest.fixture(autouse=True)
def _landmark_model_in_the_chroot(request):
    """For the tests of the real Blender binary: the chroot's user (HOME /root inside it) has
    fetched the landmark model too, as a user of the add-on from a checkout would have; the
    chroot does not share this machine's user cache."""
    if request.node.get_closest_marker("blender_binary") is None:
        return
    import os
    import shutil

    from core.errors import VidmocapError
    from core.tracks.landmarks import model

    chroot = pathlib.Path(os.environ.get("VIDMOCAP_CHROOT", "/opt/vidmocap-trixie"))
    target = chroot / "root" / ".cache" / "vidmocap"
    if not (chroot / "usr" / "bin" / "blender").exists() or (target / model.MODEL_FILE).exists():
        return
    try:
        path = model.fetch_model()
    except VidmocapError:
        return  # the tests that need the model say so themselves
    target.mkdir(parents=True, exist_ok=True)
    for name in (model.MODEL_FILE, model.LICENCE_FILE):
        shutil.copy2(os.path.join(os.path.dirname(path), name), target / name)

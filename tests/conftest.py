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


@pytest.fixture
def repo_root():
    return REPO

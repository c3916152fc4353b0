"""Fixtures every test package may use."""

import shutil

import pytest


@pytest.fixture
def manifests_copy(tmp_path, monkeypatch):
    """A copy of the shipped manifests (categories, profiles, ...) that this test may edit:
    ``$STROBENET_MANIFESTS`` points at it for the test's duration. Returns its folder."""
    from datagen.categories import manifests_dir

    folder = tmp_path / "manifests"
    shutil.copytree(manifests_dir(), folder)
    monkeypatch.setenv("STROBENET_MANIFESTS", str(folder))
    return folder

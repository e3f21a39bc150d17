"""Shared fixtures: one pipeline (models loaded once) and the demo scene with its run."""

import pytest

import shapegrasp

# Small settings so the whole suite stays within a couple of minutes on 2 cores: 32^3 mesh
# extraction, 100 sampled poses, 5 kept of a pool of 20 screened on the completed mesh.
SMALL = dict(n=100, top=5, pool=20)


@pytest.fixture(scope="session")
def pipeline():
    return shapegrasp.Pipeline(resolution=32)


@pytest.fixture(scope="session")
def scene():
    return shapegrasp.demo_scene("mug", seed=0)


@pytest.fixture(scope="session")
def demo_grasps(pipeline, scene):
    """The verified grasps of the demo scene from its uint16 depth image."""
    return pipeline.grasp(scene.depth, scene.camera, seed=0, **SMALL)

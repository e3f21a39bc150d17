"""The pipeline on the built-in demo scene: grasps, completion, depth formats, the GIL."""

import threading
import time

import numpy as np
import pytest

import shapegrasp
from conftest import SMALL


def test_demo_grasps_lie_near_the_object_sorted_best_first(pipeline, scene, demo_grasps):
    grasps = demo_grasps
    assert isinstance(grasps, shapegrasp.GraspResult)
    assert len(grasps) == SMALL["top"]
    assert grasps.hand == pipeline.hand == "dlr_hand2"
    quality = [g.quality for g in grasps]
    assert quality == sorted(quality, reverse=True), quality
    for g in grasps:
        assert isinstance(g, shapegrasp.Grasp)
        assert g.position.shape == (3,) and g.quaternion.shape == (4,)
        # The palm frame is within a hand's reach of the object (the DLR hand's fingers are
        # long: its palm sits 10-25 cm from the centroid of what it holds).
        distance = np.linalg.norm(g.position - scene.centroid)
        assert distance < 0.25, (distance, g.position, scene.centroid)
        assert abs(np.linalg.norm(g.quaternion) - 1.0) < 1e-3
        assert set(g.joints) >= set(pipeline.joint_names)
        assert g.pregrasp is not None and set(g.pregrasp) == set(g.joints)
        assert g.approach is not None and abs(np.linalg.norm(g.approach) - 1.0) < 1e-3
        # Verified: a grasp in force closure on the completed mesh has its contacts.
        if g.epsilon > 0:
            assert len(g.contacts) >= 2
            # ... on the object: within 2 cm of the true mug's box (contacts are on the
            # completed surface, whose unseen back may bulge).
            lo, hi = scene.vertices.min(axis=0), scene.vertices.max(axis=0)
            for c in g.contacts:
                assert np.all(c.point >= lo - 0.02) and np.all(c.point <= hi + 0.02), c.point
    # The screened pool yields at least one force-closure grasp on the completed mug.
    assert grasps[0].epsilon > 0, [g.epsilon for g in grasps]
    t = grasps.timings
    for key in ("cloud_s", "encode_s", "mesh_s", "grasp_network_s", "verify_s", "depth_to_grasps_s"):
        assert t[key] > 0, (key, t)
    # The completed mesh and the object cloud come with the grasps.
    assert grasps.vertices.dtype == np.float32 and grasps.vertices.shape[1] == 3
    assert grasps.faces.dtype == np.uint32 and len(grasps.faces) > 100
    assert grasps.faces.max() < len(grasps.vertices)
    assert grasps.cloud.shape[0] > 100


def test_float_metres_give_the_same_grasps_as_uint16(pipeline, scene, demo_grasps):
    metres = scene.depth.astype(np.float32) * np.float32(scene.camera.depth_scale)
    other = pipeline.grasp(metres, scene.camera, seed=0, **SMALL)
    assert len(other) == len(demo_grasps)
    for a, b in zip(demo_grasps, other):
        np.testing.assert_allclose(a.position, b.position, atol=1e-6)
        np.testing.assert_allclose(a.quaternion, b.quaternion, atol=1e-6)
        assert a.quality == pytest.approx(b.quality, abs=1e-9)
        assert a.joints == pytest.approx(b.joints, abs=1e-6)


def test_a_seed_changes_the_sampled_poses(pipeline, scene, demo_grasps):
    other = pipeline.grasp(scene.depth, scene.camera, n=100, top=5, verify=False, seed=1)
    unverified = pipeline.grasp(scene.depth, scene.camera, n=100, top=5, verify=False, seed=0)
    assert not np.allclose(other[0].position, unverified[0].position)
    # Without verification: predicted quality, no epsilon; the fingers of the best grasps are
    # closed onto the completed mesh (contacts, close_s), unless close=0.
    assert all(g.epsilon == 0 for g in unverified)
    assert any(g.contacts for g in unverified) and "close_s" in unverified.timings
    assert "verify_s" not in unverified.timings
    raw = pipeline.grasp(scene.depth, scene.camera, n=100, top=5, verify=False, seed=0, close=0)
    assert all(g.epsilon == 0 and not g.contacts for g in raw)
    assert "close_s" not in raw.timings
    # The closed grasps keep the network's predicted quality (failed closings score 0).
    assert all(any(g.quality == pytest.approx(r.quality) for r in raw) for g in unverified if g.contacts)


def test_completion_lies_within_the_object(pipeline, scene):
    c = pipeline.complete(scene.depth, scene.camera, grid_resolution=24)
    assert isinstance(c, shapegrasp.Completion)
    assert c.vertices.dtype == np.float32 and c.vertices.shape[1] == 3
    assert c.faces.dtype == np.uint32 and len(c.faces) > 100
    assert c.faces.max() < len(c.vertices)
    lo, hi = scene.vertices.min(axis=0), scene.vertices.max(axis=0)
    # The completed surface stays within the true mug's box, give or take 2 cm of the unseen
    # back and the 32^3 extraction.
    margin = 0.02
    assert np.all(c.vertices >= lo - margin), (c.vertices.min(axis=0), lo)
    assert np.all(c.vertices <= hi + margin), (c.vertices.max(axis=0), hi)
    # ... and covers most of it (the completion is not a shrunken blob).
    extent = c.vertices.max(axis=0) - c.vertices.min(axis=0)
    assert np.all(extent > 0.6 * (hi - lo)), (extent, hi - lo)
    # The occupancy grid: probabilities over the completion's cube, which holds the cloud.
    assert c.occupancy.shape == (24, 24, 24) and c.grid_resolution == 24
    assert c.occupancy.dtype == np.float32
    assert 0.0 <= c.occupancy.min() and c.occupancy.max() <= 1.0
    assert (c.occupancy > 0.5).sum() > 50
    assert np.all(c.cloud >= c.bounds_min - 1e-4) and np.all(c.cloud <= c.bounds_max + 1e-4)
    # Occupied cells lie inside the true object's box.
    centers = c.cell_centers()[c.occupancy > 0.5]
    assert np.all(centers >= lo - margin) and np.all(centers <= hi + margin)
    assert c.timings["depth_to_mesh_s"] > 0 and c.timings["occupancy_s"] > 0


def test_the_gil_is_released_while_grasping(pipeline, scene):
    ticks = []
    stop = threading.Event()

    def ticker():
        # Wakes every 5 ms; it can only run while the main thread does not hold the GIL.
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    thread = threading.Thread(target=ticker)
    thread.start()
    time.sleep(0.05)
    start = time.perf_counter()
    pipeline.grasp(scene.depth, scene.camera, n=100, top=5, verify=True, pool=20, seed=0)
    end = time.perf_counter()
    stop.set()
    thread.join()
    during = [t for t in ticks if start < t < end]
    expected = (end - start) / 0.005
    # With the GIL held throughout, the ticker would not tick at all during the call.
    assert len(during) > 0.2 * expected and len(during) >= 10, (len(during), expected, end - start)


def test_sim_check_ranks_the_grasps_that_lift_first(pipeline, scene):
    """sim_check=K: the K best verified grasps are executed in the simulator on the completed
    mesh; each gets sim_success 0 or 1, quality times it, and the ones that lift come first."""
    k = 3
    r = pipeline.grasp(scene.depth, scene.camera, n=200, top=6, verify=True, pool=20, seed=0, sim_check=k)
    assert "sim_check_s" in r.timings and r.timings["sim_check_s"] > 0
    simulated = [g for g in r if g.sim_success is not None]
    assert 1 <= len(simulated) <= k
    assert all(g.sim_success in (0.0, 1.0) for g in simulated)
    assert all(g.quality == 0 for g in simulated if g.sim_success == 0.0)
    q = [g.quality for g in r]
    assert q == sorted(q, reverse=True)
    # Every grasp carries its grip, from the completed mug's estimated mass (the default rule's
    # range, 0.1 to 0.3 rad).
    assert all(g.squeeze is not None and 0.1 <= g.squeeze <= 0.3 for g in r)
    # Verified grasps carry the planner closing's waypoints, keyed by the grasp's joints.
    for g in r:
        for w in g.waypoints or []:
            assert set(w) == set(g.joints)
    with pytest.raises(ValueError, match="sim_check"):
        pipeline.grasp(scene.depth, scene.camera, n=50, top=2, verify=False, sim_check=2)


def test_a_known_mass_sets_the_grip(pipeline, scene):
    """mass=0.4 kg (at or above the firm grip's 0.2 kg): every grasp squeezes 0.3 rad."""
    r = pipeline.grasp(scene.depth, scene.camera, n=50, top=3, verify=False, seed=0, mass=0.4)
    assert len(r) == 3 and all(g.squeeze == pytest.approx(0.3) for g in r)
    light = pipeline.grasp(scene.depth, scene.camera, n=50, top=3, verify=False, seed=0, mass=0.05)
    assert all(g.squeeze == pytest.approx(0.1) for g in light)
    with pytest.raises(ValueError, match="mass"):
        pipeline.grasp(scene.depth, scene.camera, n=50, top=2, verify=False, mass=-1.0)
    # The refused option is not left behind for the next call.
    assert len(pipeline.complete(scene.depth, scene.camera, grid_resolution=8).faces) > 0


def test_carving_empties_seen_free_space_and_bad_margins_are_refused(pipeline, scene):
    plain = pipeline.complete(scene.depth, scene.camera, grid_resolution=24)
    carved = shapegrasp.Pipeline(resolution=32, carve_margin=0.002).complete(
        scene.depth, scene.camera, grid_resolution=24
    )
    # Carving only ever removes occupancy, and here it removes some (the network's completion
    # reaches into space the camera sees as empty).
    assert np.all(carved.occupancy <= plain.occupancy + 1e-6)
    assert (carved.occupancy > 0.5).sum() < (plain.occupancy > 0.5).sum()
    for bad in (-0.01, float("nan"), 5.0):
        with pytest.raises(ValueError, match="carve margin"):
            shapegrasp.Pipeline(resolution=32, carve_margin=bad)

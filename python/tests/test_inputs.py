"""Cameras, bad input, the planner on a mesh, and the grasp-JSON reader."""

import json
import math

import numpy as np
import pytest

import shapegrasp
from shapegrasp import Camera

K = [[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]]


def test_camera_from_intrinsics_takes_3x3_and_the_ros_layout():
    pose = np.eye(4)
    pose[:3, 3] = [0.1, -0.2, 0.9]
    a = Camera.from_intrinsics(K, 640, 480, world_from_camera=pose, depth_scale=0.0005)
    b = Camera.from_intrinsics(np.array(K).ravel().tolist(), 640, 480, pose, 0.0005)
    assert a == b
    assert (a.width, a.height, a.fx, a.cy) == (640, 480, 525.0, 239.5)
    assert a.depth_scale == pytest.approx(0.0005)
    np.testing.assert_allclose(a.K, K)
    np.testing.assert_allclose(a.world_from_camera, pose, atol=1e-7)
    # Default: identity pose, millimetre depth.
    c = Camera.from_intrinsics(np.array(K), 640, 480)
    np.testing.assert_allclose(c.world_from_camera, np.eye(4))
    assert c.depth_scale == pytest.approx(0.001)


def test_camera_json_round_trip(tmp_path, scene):
    cam = scene.camera
    text = cam.to_json()
    assert Camera.from_json(text) == cam
    path = tmp_path / "camera.json"
    path.write_text(text)
    assert Camera.from_json(path) == cam
    assert Camera.from_json(str(path)) == cam
    assert Camera.from_json(json.loads(text)) == cam
    with pytest.raises(FileNotFoundError, match="nothing.json"):
        Camera.from_json(tmp_path / "nothing.json")
    with pytest.raises(ValueError, match="depth_scle"):
        Camera.from_json({"width": 4, "height": 4, "fx": 1, "fy": 1, "cx": 2, "cy": 2, "depth_scle": 1})


@pytest.mark.parametrize(
    "k, message",
    [
        ([525.0, 525.0, 319.5, 239.5], r"K must be 3x3 or the 9 .* got shape \[4\]"),
        (np.eye(2), r"got shape \[2, 2\]"),
        (np.zeros((3, 4)), r"got shape \[3, 4\]"),
        ([[525.0, 1.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]], "K"),
        ("not a matrix", "K must be an array of numbers"),
    ],
)
def test_a_bad_k_is_a_value_error(k, message):
    with pytest.raises(ValueError, match=message):
        Camera.from_intrinsics(k, 640, 480)


def test_bad_camera_arguments_are_value_errors():
    with pytest.raises(ValueError, match="world_from_camera"):
        Camera.from_intrinsics(K, 640, 480, world_from_camera=np.eye(3))
    with pytest.raises(ValueError, match="world_from_camera"):
        Camera.from_intrinsics(K, 640, 480, world_from_camera=2 * np.eye(4))  # not rigid
    with pytest.raises(ValueError, match="width"):
        Camera.from_intrinsics(K, -640, 480)
    with pytest.raises(ValueError, match="depth_scale"):
        Camera.from_intrinsics(K, 640, 480, depth_scale=math.nan)


def test_bad_depth_is_a_value_error(pipeline, scene):
    cam, depth = scene.camera, scene.depth
    with pytest.raises(ValueError, match=r"depth has shape \(480, 639\) but the camera is 640x480"):
        pipeline.grasp(depth[:, :-1], cam, n=10, top=1)
    with pytest.raises(ValueError, match=r"expected shape \(height, width\) = \(480, 640\)"):
        pipeline.complete(depth.T.copy(), cam)
    with pytest.raises(ValueError, match="uint16 .* or float32 .* got <f8"):
        pipeline.grasp(depth.astype(np.float64), cam, n=10, top=1)
    with pytest.raises(ValueError, match="got <i4"):
        pipeline.grasp(depth.astype(np.int32), cam, n=10, top=1)
    with pytest.raises(ValueError, match=r"shape \[480, 640, 1\]"):
        pipeline.grasp(depth[:, :, None], cam, n=10, top=1)
    with pytest.raises(ValueError, match="numpy array .* got list"):
        pipeline.grasp(depth.tolist(), cam, n=10, top=1)
    nan = np.full(depth.shape, np.nan, dtype=np.float32)
    with pytest.raises(ValueError, match="no valid pixel"):
        pipeline.grasp(nan, cam, n=10, top=1)
    with pytest.raises(ValueError, match="no valid pixel"):
        pipeline.complete(np.zeros_like(depth), cam)
    # Readings only beyond the camera's range are no readings either.
    far = np.full(depth.shape, 20.0, dtype=np.float32)
    with pytest.raises(ValueError, match="no reading within the camera's range 0..10 m"):
        pipeline.grasp(far, cam, n=10, top=1)
    # A flat floor and nothing on it: no object in view.
    floor = np.full(depth.shape, 1.0, dtype=np.float32)
    with pytest.raises(ValueError, match="object"):
        pipeline.grasp(floor, Camera.from_intrinsics(K, 640, 480), n=10, top=1)


def test_bad_options_are_value_errors(pipeline, scene):
    with pytest.raises(ValueError, match="n = 0"):
        pipeline.grasp(scene.depth, scene.camera, n=0)
    with pytest.raises(ValueError, match="top must be >= 0, got -1"):
        pipeline.grasp(scene.depth, scene.camera, top=-1)
    with pytest.raises(ValueError, match="grid_resolution"):
        pipeline.complete(scene.depth, scene.camera, grid_resolution=0)
    with pytest.raises(ValueError, match="resolution 4 is too small"):
        shapegrasp.Pipeline(resolution=4)


def test_a_missing_model_is_a_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="hand .*no_such_hand.* not found; looked in"):
        shapegrasp.Pipeline(hand=tmp_path / "no_such_hand")
    with pytest.raises(FileNotFoundError, match="completion model \"nothing\" not found"):
        shapegrasp.Pipeline(completion="nothing")


def box_mesh(size=(0.06, 0.06, 0.1), z0=0.0):
    """A closed box standing on z = z0, faces wound outward."""
    sx, sy, sz = (s / 2 for s in size)
    v = np.array(
        [[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (0.0, 2 * sz)], dtype=np.float64
    ) + [0.3, -0.1, z0]
    # Corner index = 4 * (x > 0) + 2 * (y > 0) + (z > 0).
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    return v, f


def test_box_mesh_is_closed_and_outward():
    v, f = box_mesh()
    tri = v[f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = tri.mean(axis=1) - v.mean(axis=0)
    assert np.all((normals * outward).sum(axis=1) > 0)


def test_plan_on_a_box_finds_force_closure_grasps():
    v, f = box_mesh()
    grasps = shapegrasp.plan(v, f, n=3, seed=0)
    assert 1 <= len(grasps) <= 3 and grasps.hand == "dlr_hand2"
    assert grasps[0].epsilon > 0, [g.epsilon for g in grasps]
    quality = [g.quality for g in grasps]
    assert quality == sorted(quality, reverse=True)
    lo, hi = v.min(axis=0), v.max(axis=0)
    for g in grasps:
        if g.epsilon > 0:
            assert len(g.contacts) >= 2
            for c in g.contacts:
                # Contacts lie on the box surface.
                assert np.all(c.point >= lo - 2e-3) and np.all(c.point <= hi + 2e-3)
        assert np.linalg.norm(g.position - v.mean(axis=0)) < 0.25  # the palm, a hand's reach away
    # Same seed, same grasps.
    again = shapegrasp.plan(v.astype(np.float32), f.astype(np.uint32), n=3, seed=0)
    assert [g.quality for g in again] == quality


def test_plan_refuses_a_bad_mesh():
    v, f = box_mesh()
    with pytest.raises(ValueError, match="face 0 refers to vertex 99"):
        shapegrasp.plan(v, np.vstack([[0, 1, 99], f]), n=1)
    with pytest.raises(ValueError, match="no faces"):
        shapegrasp.plan(v, np.zeros((0, 3), dtype=np.uint32), n=1)
    with pytest.raises(ValueError, match="non-finite"):
        shapegrasp.plan(np.vstack([v[:-1], [np.nan, 0, 0]]), f, n=1)
    with pytest.raises(ValueError, match="integer"):
        shapegrasp.plan(v, f.astype(np.float64), n=1)
    with pytest.raises(ValueError, match=r"vertices must have shape \(N, 3\)"):
        shapegrasp.plan(v[:, :2], f, n=1, table_z=None)
    with pytest.raises(FileNotFoundError):
        shapegrasp.plan(v, f, hand="/no/such/hand.urdf", n=1)


RECORD = {
    "position": [0.1, 0.2, 0.3],
    "orientation": [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)],
    "joints": {"j1": 0.5},
    "pregrasp": {"j1": 0.1},
    "approach": [0.0, 0.0, -1.0],
    "squeeze": 0.15,
    "epsilon": 0.2,
    "quality": 0.06,
    "robust": False,
    "contacts": [{"point": [0, 0, 0], "normal": [0, 0, 1], "link": "tip", "central": True}],
}


def test_a_grasp_record_reads_and_writes_back():
    g = shapegrasp.Grasp.from_record(RECORD)
    assert g.to_record() == RECORD
    # The quaternion is [qx, qy, qz, qw]: this one turns 90 degrees about z.
    np.testing.assert_allclose(g.rotation, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(g.quaternion_wxyz, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    np.testing.assert_allclose(g.matrix[:3, 3], RECORD["position"])
    assert g.contacts[0].link == "tip" and g.robust is False and g.volume is None
    assert g.squeeze == 0.15
    minimal = {k: RECORD[k] for k in ("position", "orientation", "joints", "epsilon", "quality")}
    m = shapegrasp.Grasp.from_record(minimal)
    assert m.pregrasp is None and m.approach is None and m.contacts == []
    with pytest.raises(ValueError, match="missing field 'quality'"):
        shapegrasp.Grasp.from_record({k: v for k, v in minimal.items() if k != "quality"})
    with pytest.raises(ValueError, match="'position' must be 3 finite numbers"):
        shapegrasp.Grasp.from_record({**minimal, "position": [0, 0]})


def test_grasps_from_json_reads_a_grasp_file_and_round_trips(demo_grasps):
    text = json.dumps({"hand": "h", "frame": "world", "grasps": [RECORD], "timings": {"cloud_s": 0.5}})
    r = shapegrasp.grasps_from_json(text)
    assert len(r) == 1 and r.hand == "h" and r.timings == {"cloud_s": 0.5} and r.vertices is None
    again = shapegrasp.grasps_from_json(demo_grasps.to_json())
    assert len(again) == len(demo_grasps) and again.timings == demo_grasps.timings
    for a, b in zip(again, demo_grasps):
        np.testing.assert_array_equal(a.position, b.position)
        assert a.joints == b.joints and a.quality == b.quality
    with pytest.raises(ValueError, match="not valid grasp JSON"):
        shapegrasp.grasps_from_json("{")
    with pytest.raises(ValueError, match="'grasps' list"):
        shapegrasp.grasps_from_json({"hand": "h"})
    with pytest.raises(ValueError, match="frame"):
        shapegrasp.grasps_from_json({"frame": "object", "grasps": []})

"""shapegrasp.Client against a real `shapegrasp serve` on a loopback port: the same grasps as the
in-process pipeline, the completed mesh, and the errors as Python exceptions.

The server binary is $SHAPEGRASP_BIN (.ci/run sets it to target/release/shapegrasp, which
`cargo test --workspace --release` builds), else target/release/shapegrasp of this checkout;
without either the tests skip and say so.
"""

import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import shapegrasp

from conftest import SMALL

REPO = Path(__file__).resolve().parents[2]


def _binary():
    given = os.environ.get("SHAPEGRASP_BIN")
    if given:
        if not Path(given).is_file():
            pytest.fail(f"SHAPEGRASP_BIN={given} does not exist")
        return given
    default = REPO / "target" / "release" / "shapegrasp"
    if not default.is_file():
        pytest.skip(f"no shapegrasp binary (build it: cargo build --release; or set SHAPEGRASP_BIN): {default}")
    return str(default)


class Server:
    """`shapegrasp serve` on 127.0.0.1 with a free port (the settings of the in-process tests)."""

    def __init__(self, *extra):
        args = [_binary(), "-q", "serve", "--addr", "127.0.0.1:0", "--resolution", "32", *extra]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if "listening on " not in line:
            self.proc.kill()
            raise RuntimeError(f"server did not start: {line!r} {self.proc.stderr.read()}")
        self.url = line.split("listening on ")[1].strip()
        # Keep draining stdout so the server never blocks on a full pipe.
        threading.Thread(target=self.proc.stdout.read, daemon=True).start()

    def stop(self):
        self.proc.terminate()
        assert self.proc.wait(timeout=30) == 0, self.proc.stderr.read()


@pytest.fixture(scope="module")
def server():
    s = Server()
    yield s
    s.stop()


def test_grasps_over_http_equal_the_in_process_ones(server, pipeline, scene, demo_grasps):
    client = shapegrasp.Client(server.url)
    assert client.health()
    info = client.info()
    assert info["hand"]["name"] == pipeline.hand
    assert set(pipeline.joint_names) <= set(info["hand"]["joints"])
    remote = client.grasp(scene.depth, scene.camera, seed=0, verify=True, **SMALL)
    assert isinstance(remote, shapegrasp.GraspResult) and len(remote) == len(demo_grasps) == SMALL["top"]
    assert remote.hand == demo_grasps.hand
    # Same models, options and seed: the same grasps, number for number.
    for r, g in zip(remote, demo_grasps):
        np.testing.assert_allclose(r.position, g.position, atol=1e-6)
        np.testing.assert_allclose(r.quaternion, g.quaternion, atol=1e-6)
        assert r.joints.keys() == g.joints.keys()
        assert r.quality == pytest.approx(g.quality, abs=1e-9)
        assert r.approach is not None and r.pregrasp
    assert remote.timings["depth_to_grasps_s"] > 0
    # float32 metres over the wire give the same answer as uint16.
    metres = (scene.depth.astype(np.float32) * scene.camera.depth_scale).astype(np.float32)
    again = client.grasp(metres, scene.camera, seed=0, verify=True, **SMALL)
    np.testing.assert_allclose(again[0].position, remote[0].position, atol=1e-6)


def test_completion_over_http(server, pipeline, scene):
    completion = shapegrasp.Client(server.url).complete(scene.depth, scene.camera)
    local = pipeline.complete(scene.depth, scene.camera)
    assert completion.vertices.dtype == np.float32 and completion.faces.dtype == np.uint32
    assert completion.vertices.shape == local.vertices.shape
    assert completion.faces.shape == local.faces.shape
    np.testing.assert_allclose(completion.vertices, local.vertices, atol=1e-6)
    assert int(completion.faces.max()) < len(completion.vertices)
    assert completion.timings["mesh_s"] > 0


def test_bad_requests_raise_with_the_services_message(server, scene):
    client = shapegrasp.Client(server.url)
    with pytest.raises(ValueError, match="(?i)depth"):
        client.grasp(np.full(scene.depth.shape, np.nan, np.float32), scene.camera)
    with pytest.raises(ValueError, match="in view"):
        client.grasp(np.zeros_like(scene.depth), scene.camera)
    with pytest.raises(ValueError, match="n"):
        client.grasp(scene.depth, scene.camera, n=0)
    with pytest.raises(ValueError, match="uint16 or float32"):
        client.grasp(scene.depth.astype(np.int32), scene.camera)
    # The server is still there and right.
    assert len(client.grasp(scene.depth, scene.camera, **SMALL)) == SMALL["top"]
    with pytest.raises(ValueError, match="http://"):
        shapegrasp.Client("localhost:1")
    with pytest.raises(ConnectionError):
        shapegrasp.Client("http://127.0.0.1:9", timeout=5).info()


def test_token(tmp_path, scene):
    token = tmp_path / "token"
    token.write_text("s3cret-token\n")
    s = Server("--token-file", str(token))
    try:
        assert shapegrasp.Client(s.url).health()  # /healthz needs no token
        with pytest.raises(PermissionError):
            shapegrasp.Client(s.url).info()
        with pytest.raises(PermissionError):
            shapegrasp.Client(s.url, token="wrong").info()
        assert shapegrasp.Client(s.url, token="s3cret-token").info()["hand"]["name"]
    finally:
        s.stop()

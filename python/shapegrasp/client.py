"""A client of the grasp service (`shapegrasp serve`, docs/SERVE.md), standard library + numpy.

It returns the same types as the in-process API: the service answers the project's grasp file,
which :func:`shapegrasp.grasps_from_json` reads, exactly as :meth:`shapegrasp.Pipeline.grasp`
does with its own output.

Example::

    import shapegrasp
    client = shapegrasp.Client("http://127.0.0.1:8080")
    scene = shapegrasp.demo_scene("mug")
    for g in client.grasp(scene.depth, scene.camera, top=5):
        print(g.position, g.quaternion, g.quality)
"""

from __future__ import annotations

import base64
import io
import json
import urllib.error
import urllib.request
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ._types import Completion, GraspResult, grasps_from_json

__all__ = ["Client", "ServiceError", "ServiceBusy"]


class ServiceError(RuntimeError):
    """The service answered an error it does not blame on the request (5xx).

    Attributes:
        status: the HTTP status.
        code: the service's error code (``internal``, ``timeout``, ...; docs/SERVE.md).
        request_id: the request's id in the service's logs.
    """

    def __init__(self, message: str, status: int, code: str, request_id: str = ""):
        super().__init__(message)
        self.status, self.code, self.request_id = status, code, request_id


class ServiceBusy(ServiceError):
    """The service's queue is full (503); try again after :attr:`retry_after` seconds."""

    def __init__(self, message: str, status: int, code: str, request_id: str = "", retry_after: float = 1.0):
        super().__init__(message, status, code, request_id)
        self.retry_after = retry_after


class Client:
    """A connection to a grasp service.

    Args:
        url: the service's base URL, e.g. ``http://127.0.0.1:8080``.
        token: the bearer token when the service was started with ``--token-file``.
        timeout: seconds to wait for an answer (a grasp request takes about a second).

    Errors are the in-process API's: ``ValueError`` for a request the service refused as bad
    input (with the service's message, which names the problem), ``PermissionError`` for a
    missing or wrong token, :class:`ServiceBusy` when its queue is full, :class:`ServiceError`
    for other server-side failures (5xx), ``ConnectionError`` when it cannot be reached.
    """

    def __init__(self, url: str, token: Optional[str] = None, timeout: float = 120.0):
        if not url.startswith(("http://", "https://")):
            raise ValueError(f"service URL must start with http:// or https://, got {url!r}")
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = float(timeout)

    def health(self) -> bool:
        """Whether the service answers ``GET /healthz`` with 200."""
        try:
            self._request("GET", "/healthz")
            return True
        except (ConnectionError, ServiceError):
            return False

    def info(self) -> Dict[str, Any]:
        """``GET /v1/info``: hand (name, joints), models with their sha256, defaults, limits."""
        _, body = self._request("GET", "/v1/info")
        return json.loads(body)

    def grasp(
        self,
        depth: np.ndarray,
        camera: Any,
        n: Optional[int] = None,
        top: Optional[int] = None,
        verify: Optional[bool] = None,
        pool: Optional[int] = None,
        seed: Optional[int] = None,
        sim_check: Optional[int] = None,
        mass: Optional[float] = None,
        close: Optional[int] = None,
    ) -> GraspResult:
        """Depth image -> ranked grasps, computed by the service (world frame).

        Args as :meth:`shapegrasp.Pipeline.grasp` (``depth``: (height, width) uint16 in the
        camera's ``depth_scale`` units or float32 metres; ``camera``: a
        :class:`shapegrasp.Camera`, its JSON text or dict); options left None take the
        service's defaults (``info()["defaults"]``).

        Returns a :class:`shapegrasp.GraspResult` with ``timings`` (no mesh or cloud: ask
        :meth:`complete` for the mesh).
        """
        options = {
            "n": n,
            "top": top,
            "verify": verify,
            "pool": pool,
            "seed": seed,
            "sim_check": sim_check,
            "mass": mass,
            "close": close,
        }
        _, body = self._request("POST", "/v1/grasp", self._payload(depth, camera, options))
        return grasps_from_json(body)

    def complete(self, depth: np.ndarray, camera: Any, seed: Optional[int] = None) -> Completion:
        """Depth image -> completed mesh, computed by the service (world frame).

        Returns a :class:`shapegrasp.Completion` with ``vertices``, ``faces`` and ``timings``;
        the service sends no cloud or occupancy grid, so ``cloud`` is empty and ``occupancy``
        is an empty (0, 0, 0) array with zero bounds.
        """
        headers, body = self._request("POST", "/v1/complete", self._payload(depth, camera, {"seed": seed}))
        vertices, faces = _read_ply(body)
        timings = json.loads(headers.get("x-timings") or "{}")
        return Completion(
            vertices=vertices,
            faces=faces,
            cloud=np.zeros((0, 3), np.float32),
            occupancy=np.zeros((0, 0, 0), np.float32),
            bounds_min=np.zeros(3),
            bounds_max=np.zeros(3),
            timings={str(k): float(v) for k, v in timings.items()},
        )

    def _payload(self, depth: Any, camera: Any, options: Mapping[str, Any]) -> bytes:
        depth = np.asarray(depth)
        if depth.ndim != 2 or depth.dtype not in (np.uint16, np.float32):
            raise ValueError(
                f"depth must be a (height, width) array of uint16 or float32, got {depth.dtype} {depth.shape}"
            )
        buf = io.BytesIO()
        np.save(buf, np.ascontiguousarray(depth), allow_pickle=False)
        if hasattr(camera, "to_json"):
            camera = json.loads(camera.to_json())
        elif isinstance(camera, (str, bytes)):
            camera = json.loads(camera)
        if not isinstance(camera, Mapping):
            raise ValueError("camera must be a shapegrasp.Camera, its JSON text or a dict")
        body = {
            "depth_base64": base64.b64encode(buf.getvalue()).decode("ascii"),
            "camera": dict(camera),
            "options": {k: v for k, v in options.items() if v is not None},
        }
        return json.dumps(body).encode("utf-8")

    def _request(self, method: str, path: str, body: Optional[bytes] = None) -> Tuple[Mapping[str, str], bytes]:
        req = urllib.request.Request(self.url + path, data=body, method=method)
        if body is not None:
            req.add_header("Content-Type", "application/json")
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                return {k.lower(): v for k, v in r.headers.items()}, r.read()
        except urllib.error.HTTPError as e:
            raise _error(e) from None
        except (urllib.error.URLError, OSError) as e:
            reason = getattr(e, "reason", e)
            raise ConnectionError(f"{self.url}: {reason}") from None


def _error(e: "urllib.error.HTTPError") -> Exception:
    """The exception of an error answer ``{"error": {"code", "message"}}``."""
    raw = e.read()
    try:
        err = json.loads(raw)["error"]
        code, message = str(err["code"]), str(err["message"])
    except (ValueError, KeyError, TypeError):
        code, message = "http", raw.decode("utf-8", "replace").strip() or e.reason
    request_id = e.headers.get("x-request-id", "") if e.headers else ""
    if e.code == 401:
        return PermissionError(message)
    if e.code == 503 and code == "busy":
        retry = e.headers.get("Retry-After", "1") if e.headers else "1"
        try:
            retry_after = float(retry)
        except ValueError:
            retry_after = 1.0
        return ServiceBusy(message, e.code, code, request_id, retry_after)
    if 400 <= e.code < 500:
        return ValueError(message)
    return ServiceError(message, e.code, code, request_id)


def _read_ply(data: bytes) -> Tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the service's binary PLY (float x, y, z; uchar-counted int
    lists), the layout `geometry::io::ply::write_binary` writes. Written here because the
    standard library has no PLY reader and the package depends on numpy only."""
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise ServiceError("the service's mesh is not a PLY file", 200, "bad_answer")
    header = data[:end].decode("ascii", "replace").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise ServiceError("the service's PLY is not binary little endian", 200, "bad_answer")
    counts: Dict[str, int] = {}
    for line in header:
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3:
            counts[words[1]] = int(words[2])
    nv, nf = counts.get("vertex", 0), counts.get("face", 0)
    body = data[end + len(b"end_header\n") :]
    vertices = np.frombuffer(body, dtype="<f4", count=3 * nv).reshape(nv, 3).copy()
    face_dtype = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    faces = np.frombuffer(body, dtype=face_dtype, count=nf, offset=12 * nv)
    if nf and not np.all(faces["n"] == 3):
        raise ServiceError("the service's PLY has faces that are not triangles", 200, "bad_answer")
    return vertices, faces["i"].astype(np.uint32)

"""The result types of shapegrasp, in pure Python (numpy only).

They are read from the project's grasp JSON (``planner::format::GraspFile``, docs/GRASPS.md):
the in-process API (`Pipeline.grasp`, `plan`) and an HTTP client, whose answers are the same
JSON, build them through one reader, :func:`grasps_from_json`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

__all__ = [
    "Contact",
    "Grasp",
    "GraspResult",
    "Completion",
    "grasps_from_json",
    "quaternion_to_matrix",
]


def _vector(record: Mapping[str, Any], key: str, n: int, where: str) -> np.ndarray:
    if key not in record:
        raise ValueError(f"{where}: missing field {key!r}")
    v = np.asarray(record[key], dtype=np.float64)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{where}: {key!r} must be {n} finite numbers, got {record[key]!r}")
    return v


def _joints(value: Any, key: str, where: str) -> Dict[str, float]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: {key!r} must be an object of joint name -> radians")
    return {str(k): float(v) for k, v in value.items()}


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """The 3x3 rotation matrix of a quaternion ``[qx, qy, qz, qw]`` (normalised first)."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class Contact:
    """A contact of a grasp with the object (world frame).

    Attributes:
        point: contact point on the object surface, metres, shape (3,).
        normal: outward unit surface normal of the object, shape (3,).
        link: URDF name of the touching link.
        central: whether the contact is at a central contact point of the link.
    """

    point: np.ndarray
    normal: np.ndarray
    link: str
    central: bool

    @classmethod
    def from_record(cls, d: Mapping[str, Any], where: str = "contact") -> "Contact":
        """A contact from one ``contacts`` entry of a grasp record."""
        return cls(
            point=_vector(d, "point", 3, where),
            normal=_vector(d, "normal", 3, where),
            link=str(d.get("link", "")),
            central=bool(d.get("central", False)),
        )

    def to_record(self) -> Dict[str, Any]:
        """The contact as a grasp-file entry."""
        return {
            "point": self.point.tolist(),
            "normal": self.normal.tolist(),
            "link": self.link,
            "central": self.central,
        }


@dataclass
class Grasp:
    """One grasp of the hand, in the world frame.

    Attributes:
        position: palm frame origin, metres, shape (3,).
        quaternion: palm frame orientation as ``[qx, qy, qz, qw]`` (scalar LAST, the order of
            the grasp JSON's ``orientation``, ROS ``geometry_msgs/Quaternion`` and SciPy's
            ``Rotation.from_quat``), shape (4,). Open3D's and Eigen's constructors take
            ``[w, x, y, z]``: use :attr:`quaternion_wxyz`, or :attr:`rotation` / :attr:`matrix`.
        joints: joint angles of the grasp by URDF joint name, radians (mimic joints included).
        pregrasp: the opened posture the hand approaches with (joint name -> radians), or None.
        approach: unit direction the palm travels over the last centimetres, shape (3,), or None.
        waypoints: finger configurations the closing passes through between ``pregrasp`` and
            ``joints`` (a list of joint name -> radians, in order), or None (straight line).
        squeeze: how firmly to grip: how far (radians) the finger targets move on past
            ``joints`` along each finger's closing direction, or None (the executor's default).
        quality: the ranking score (predicted quality, or the verified robust quality).
        epsilon: Ferrari-Canny epsilon of the contacts (0: not in force closure, or unverified).
        contacts: the contacts (empty when the grasp was not closed onto a surface).
        volume: grasp wrench space volume, or None.
        robust: whether the pose-uncertainty check passed, or None.
        sim_success: share of simulated lifts, or None.

    Executing it: palm at the pose backed off along ``-approach`` with the fingers at
    ``pregrasp``; move along ``approach`` to the pose; close through ``waypoints`` to
    ``joints`` and on by ``squeeze``; lift.
    """

    position: np.ndarray
    quaternion: np.ndarray
    joints: Dict[str, float]
    quality: float
    epsilon: float
    pregrasp: Optional[Dict[str, float]] = None
    approach: Optional[np.ndarray] = None
    waypoints: Optional[List[Dict[str, float]]] = None
    squeeze: Optional[float] = None
    contacts: List[Contact] = field(default_factory=list)
    volume: Optional[float] = None
    robust: Optional[bool] = None
    sim_success: Optional[float] = None

    @classmethod
    def from_record(cls, d: Mapping[str, Any], where: str = "grasp") -> "Grasp":
        """A grasp from one record of the grasp JSON's ``grasps`` list (a dict).

        Required: position, orientation, joints, epsilon, quality; the rest is optional.
        Unknown keys are ignored (files from newer writers still read). Raises ValueError for a
        missing or malformed field.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"{where}: a grasp record must be an object, got {type(d).__name__}")
        for key in ("joints", "epsilon", "quality"):
            if key not in d:
                raise ValueError(f"{where}: missing field {key!r}")
        approach = d.get("approach")
        pregrasp = d.get("pregrasp")
        waypoints = d.get("waypoints")
        if waypoints is not None and not isinstance(waypoints, list):
            raise ValueError(f"{where}: waypoints must be a list of joint maps")
        return cls(
            position=_vector(d, "position", 3, where),
            quaternion=_vector(d, "orientation", 4, where),
            joints=_joints(d["joints"], "joints", where),
            quality=float(d["quality"]),
            epsilon=float(d["epsilon"]),
            pregrasp=None if pregrasp is None else _joints(pregrasp, "pregrasp", where),
            approach=None if approach is None else _vector(d, "approach", 3, where),
            waypoints=None
            if waypoints is None
            else [_joints(w, f"waypoints[{k}]", where) for k, w in enumerate(waypoints)],
            squeeze=None if d.get("squeeze") is None else float(d["squeeze"]),
            contacts=[
                Contact.from_record(c, f"{where} contact {i}")
                for i, c in enumerate(d.get("contacts") or [])
            ],
            volume=None if d.get("volume") is None else float(d["volume"]),
            robust=None if d.get("robust") is None else bool(d["robust"]),
            sim_success=None if d.get("sim_success") is None else float(d["sim_success"]),
        )

    def to_record(self) -> Dict[str, Any]:
        """The grasp as a grasp-file record (the inverse of :meth:`from_record`)."""
        d: Dict[str, Any] = {
            "position": self.position.tolist(),
            "orientation": self.quaternion.tolist(),
            "joints": dict(self.joints),
        }
        if self.pregrasp is not None:
            d["pregrasp"] = dict(self.pregrasp)
        if self.approach is not None:
            d["approach"] = self.approach.tolist()
        if self.waypoints is not None:
            d["waypoints"] = [dict(w) for w in self.waypoints]
        d["epsilon"] = self.epsilon
        d["quality"] = self.quality
        if self.squeeze is not None:
            d["squeeze"] = self.squeeze
        for key in ("volume", "robust", "sim_success"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        d["contacts"] = [c.to_record() for c in self.contacts]
        return d

    @property
    def quaternion_wxyz(self) -> np.ndarray:
        """The orientation as ``[qw, qx, qy, qz]`` (scalar first: Open3D, Eigen, transforms3d)."""
        x, y, z, w = self.quaternion
        return np.array([w, x, y, z])

    @property
    def rotation(self) -> np.ndarray:
        """The palm frame's orientation as a 3x3 rotation matrix (world from palm)."""
        return quaternion_to_matrix(self.quaternion)

    @property
    def matrix(self) -> np.ndarray:
        """The palm frame's pose as a 4x4 homogeneous matrix (world from palm)."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.position
        return m


class GraspResult(list):
    """The grasps of one run, best first (a list of :class:`Grasp`), with what came with them.

    Attributes:
        hand: the hand's name.
        timings: wall time of each stage in seconds (``cloud_s``, ``encode_s``, ``mesh_s``,
            ``grid_s``, ``grasp_network_s``, ``verify_s``, ``depth_to_grasps_s``, ...; empty
            when the source had none).
        vertices, faces: the completed mesh, float32 (N, 3) and uint32 (M, 3), world frame
            (None when the result was read from JSON alone).
        cloud: the segmented object cloud, float32 (K, 3) (None likewise).
    """

    def __init__(
        self,
        grasps: List[Grasp] = (),
        hand: str = "",
        timings: Optional[Dict[str, float]] = None,
        vertices: Optional[np.ndarray] = None,
        faces: Optional[np.ndarray] = None,
        cloud: Optional[np.ndarray] = None,
    ):
        super().__init__(grasps)
        self.hand = hand
        self.timings: Dict[str, float] = dict(timings or {})
        self.vertices = vertices
        self.faces = faces
        self.cloud = cloud

    def to_json(self) -> str:
        """The grasp JSON (the project's grasp file) of these grasps."""
        d: Dict[str, Any] = {"hand": self.hand, "frame": "world", "grasps": [g.to_record() for g in self]}
        if self.timings:
            d["timings"] = self.timings
        return json.dumps(d)

    def __repr__(self) -> str:
        return f"GraspResult({len(self)} grasps, hand={self.hand!r}, timings={self.timings!r})"


def grasps_from_json(source: Any) -> GraspResult:
    """Reads a grasp file (the project's grasp JSON, docs/GRASPS.md): its text, bytes, or the
    parsed dict. Returns the grasps best first as a :class:`GraspResult` with ``hand`` and
    ``timings``. Raises ValueError when it is not a grasp file (no ``grasps`` list, a frame other
    than ``world``, a malformed record).
    """
    if isinstance(source, (str, bytes, bytearray)):
        try:
            source = json.loads(source)
        except json.JSONDecodeError as e:
            raise ValueError(f"not valid grasp JSON: {e}") from None
    if not isinstance(source, Mapping) or not isinstance(source.get("grasps"), list):
        raise ValueError("a grasp file must be an object with a 'grasps' list")
    frame = source.get("frame", "world")
    if frame != "world":
        raise ValueError(f"grasp file frame must be 'world', got {frame!r}")
    grasps = [Grasp.from_record(r, f"grasp {i}") for i, r in enumerate(source["grasps"])]
    timings = source.get("timings") or {}
    return GraspResult(
        grasps,
        hand=str(source.get("hand", "")),
        timings={str(k): float(v) for k, v in timings.items()},
    )


@dataclass
class Completion:
    """A completed object (world frame, metres).

    Attributes:
        vertices: mesh vertices, float32 (N, 3).
        faces: mesh triangles, uint32 (M, 3) (empty when no probability is above 0.5).
        cloud: the segmented object cloud the completion started from, float32 (K, 3).
        occupancy: occupancy probabilities on a dense grid, float32 (R, R, R), C order
            ``[x][y][z]``: value ``[i, j, k]`` is at the cell centre
            ``bounds_min + (np.array([i, j, k]) + 0.5) / R * (bounds_max - bounds_min)``.
        bounds_min, bounds_max: the grid's corners, shape (3,) (the completion's cube).
        timings: wall time of each stage in seconds (``cloud_s``, ``encode_s``, ``mesh_s``,
            ``depth_to_mesh_s``, ``occupancy_s``, ...).
    """

    vertices: np.ndarray
    faces: np.ndarray
    cloud: np.ndarray
    occupancy: np.ndarray
    bounds_min: np.ndarray
    bounds_max: np.ndarray
    timings: Dict[str, float]

    @property
    def grid_resolution(self) -> int:
        """Cells per axis R of :attr:`occupancy`."""
        return int(self.occupancy.shape[0])

    def cell_centers(self) -> np.ndarray:
        """The world coordinates of every occupancy cell centre, float64 (R, R, R, 3)."""
        r = self.grid_resolution
        i = (np.arange(r) + 0.5) / r
        g = np.stack(np.meshgrid(i, i, i, indexing="ij"), axis=-1)
        return self.bounds_min + g * (self.bounds_max - self.bounds_min)

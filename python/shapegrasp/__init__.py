"""shapegrasp: grasp unseen objects with a multi-fingered hand from one depth image.

depth image -> segmented object cloud -> VQDIF shape completion -> mesh -> two-stage grasp
network -> optional verification by the analytical planner, in-process (Rust, through PyO3).

Example (the built-in demo scene; any depth camera works the same way)::

    import shapegrasp
    scene = shapegrasp.demo_scene("mug", seed=0)
    pipeline = shapegrasp.Pipeline()
    grasps = pipeline.grasp(scene.depth, scene.camera, n=100, top=5)
    for g in grasps:
        print(g.position, g.quaternion, g.quality)   # quaternion is [qx, qy, qz, qw]
    print(grasps.timings)

Conventions: world frame, metres; depth images are numpy arrays of shape (height, width),
uint16 (multiplied by ``camera.depth_scale``) or float32 metres (NaN or 0: no reading).
Errors: ValueError for bad input (wrong dtype or shape, a camera that does not fit, no object
in view), FileNotFoundError for a model or hand found nowhere, OSError for other I/O,
RuntimeError otherwise; messages are the Rust library's. Every computing call releases the GIL.
"""

from __future__ import annotations

import os
from typing import NamedTuple, Optional, Union

import numpy as np

from . import _shapegrasp
from ._shapegrasp import Camera
from .client import Client, ServiceBusy, ServiceError
from ._types import (
    Completion,
    Contact,
    Grasp,
    GraspResult,
    grasps_from_json,
    quaternion_to_matrix,
)

__version__ = _shapegrasp.__version__

__all__ = [
    "Camera",
    "Client",
    "ServiceBusy",
    "ServiceError",
    "Completion",
    "Contact",
    "DemoScene",
    "Grasp",
    "GraspResult",
    "Pipeline",
    "demo_scene",
    "grasps_from_json",
    "plan",
    "quaternion_to_matrix",
]

PathLike = Union[str, "os.PathLike[str]", None]


class Pipeline:
    """The grasp pipeline with its models loaded once; call :meth:`grasp` per image.

    Args:
        hand: the hand: a directory with hand.json (or one URDF), a .json sidecar, a .urdf, or
            a name looked for in ``$SHAPEGRASP_HOME/hands`` (None: the built-in dlr_hand2).
        completion: the completion model directory or name (None: the built-in completion-cpu).
        model: the grasp model directory or name (None: the built-in grasp-cpu; it must have
            been trained for ``hand``).
        resolution: final resolution of the mesh extraction (at least 8; 64 as the CLI's
            ``grasp``, 32 is about 4x faster and coarser).
        carve_margin: carve the space the depth image proves empty, and the space below the
            table, out of the completion (and the mesh the grasps are verified on), this many
            metres short of the observed surface (0.002: the CLI's ``complete``); None (default,
            as ``grasp``): the network's completion as it is.

    Raises FileNotFoundError naming every place looked in when a model or hand is found
    nowhere, ValueError for a bad option or a malformed model file.
    """

    def __init__(
        self,
        hand: PathLike = None,
        completion: PathLike = None,
        model: PathLike = None,
        resolution: int = 64,
        carve_margin: Optional[float] = None,
    ):
        self._native = _shapegrasp._Pipeline(
            hand=_path(hand),
            completion=_path(completion),
            model=_path(model),
            resolution=resolution,
            carve_margin=carve_margin,
        )

    @property
    def hand(self) -> str:
        """The hand's name."""
        return self._native.hand_name

    @property
    def joint_names(self) -> list:
        """The hand's joint names (URDF), in order."""
        return self._native.joint_names

    @property
    def resolution(self) -> int:
        """The mesh extraction's resolution."""
        return self._native.resolution

    @property
    def model_load_s(self) -> float:
        """Seconds spent loading the models."""
        return self._native.model_load_s

    def complete(self, depth: np.ndarray, camera: Camera, grid_resolution: int = 32, seed: int = 0) -> Completion:
        """Depth image -> completed mesh and occupancy grid (no grasps).

        Args:
            depth: (height, width) uint16 (times ``camera.depth_scale``) or float32 metres.
            camera: the camera that took it (its size must be the image's).
            grid_resolution: cells per axis R of the returned occupancy grid (1..256).
            seed: seed of the table RANSAC.

        Returns a :class:`Completion`. Raises ValueError for bad input or no object in view.
        """
        v, f, cloud, occ, lo, hi, timings = self._native.complete(
            depth, camera, grid_resolution=grid_resolution, seed=seed
        )
        return Completion(
            vertices=v,
            faces=f,
            cloud=cloud,
            occupancy=occ,
            bounds_min=np.asarray(lo, dtype=np.float64),
            bounds_max=np.asarray(hi, dtype=np.float64),
            timings=timings,
        )

    def grasp(
        self,
        depth: np.ndarray,
        camera: Camera,
        n: int = 1000,
        top: int = 10,
        verify: bool = True,
        pool: int = 50,
        seed: int = 0,
        sim_check: int = 0,
        mass: Optional[float] = None,
        close: int = 10,
    ) -> GraspResult:
        """Depth image -> ranked grasps (world frame).

        Args:
            depth: (height, width) uint16 (times ``camera.depth_scale``) or float32 metres.
            camera: the camera that took it.
            n: hand poses sampled from the network's first stage.
            top: grasps returned (best first).
            verify: close the fingers of each kept grasp onto the completed mesh and score it
                there (epsilon, robust quality, contacts), and re-rank; without it, quality is
                the network's prediction and each grasp's fingers are closed onto the completed
                mesh from its pre-grasp posture (the ``close`` best), in the network's order.
            pool: with ``verify``, screen this many best predictions on the completed mesh
                first and keep the ``top`` best of them (0 or <= top: no screening).
            seed: seed of pose sampling and the table RANSAC (same seed, same grasps).
            sim_check: with ``verify``, execute this many best verified grasps in the physics
                simulator on the completed mesh and rank those that lift first (their
                ``sim_success`` 1; the failed ones' 0, with quality 0); 0: no simulation.
            mass: the object's mass in kg, when known: every grasp's grip (``squeeze``)
                follows it; None: estimated from the completed shape's volume.
            close: without ``verify``, close the fingers of this many best grasps onto the
                completed mesh; 0: the network's regressed joints as they come (they usually
                reach into the object).

        Returns a :class:`GraspResult`: a list of :class:`Grasp`, best first, with
        ``.timings`` (seconds per stage), ``.hand``, and the completed mesh
        (``.vertices``, ``.faces``) and object ``.cloud``.
        """
        text, vertices, faces, cloud = self._native.grasp(
            depth,
            camera,
            n=n,
            top=top,
            verify=verify,
            pool=pool,
            seed=seed,
            sim_check=sim_check,
            mass=mass,
            close=close,
        )
        result = grasps_from_json(text)
        result.vertices, result.faces, result.cloud = vertices, faces, cloud
        return result

    def __repr__(self) -> str:
        return f"Pipeline(hand={self.hand!r}, resolution={self.resolution})"


def plan(
    vertices: np.ndarray,
    faces: np.ndarray,
    hand: PathLike = None,
    n: int = 10,
    seed: int = 0,
    table_z: Union[float, str, None] = "lowest",
) -> GraspResult:
    """The analytical planner (simulated annealing over hand poses, fingers closed onto the
    surface, Ferrari-Canny epsilon, +-2 cm robustness check) on one mesh, as ``shapegrasp plan``.

    Args:
        vertices: (N, 3) vertex positions, metres, world frame (any float dtype).
        faces: (M, 3) triangles as vertex indices (any integer dtype), faces wound outward.
        hand: the hand (as for :class:`Pipeline`; None: dlr_hand2).
        n: grasps asked for (the planner returns at most this many).
        seed: seed of the search (same seed, same grasps).
        table_z: height (world z) of the table the object stands on; ``"lowest"`` (default):
            the mesh's lowest vertex; None: no table.

    Returns a :class:`GraspResult` (best first; ``epsilon > 0`` means force closure).
    """
    v = np.asarray(vertices)
    if not np.issubdtype(v.dtype, np.number) or np.issubdtype(v.dtype, np.complexfloating):
        raise ValueError(f"vertices must be real numbers, got dtype {v.dtype}")
    v = np.ascontiguousarray(v, dtype=np.float32)
    f = np.asarray(faces)
    if not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be integer vertex indices, got dtype {f.dtype}")
    if v.ndim != 2 or f.ndim != 2:
        raise ValueError(f"vertices and faces must be 2-D (N, 3) and (M, 3), got shapes {v.shape} and {f.shape}")
    if f.size and (f.min() < 0 or f.max() > np.iinfo(np.uint32).max):
        raise ValueError("faces hold a negative or too large vertex index")
    f = np.ascontiguousarray(f, dtype=np.uint32)
    if isinstance(table_z, str):
        if table_z != "lowest":
            raise ValueError(f"table_z must be a number, 'lowest' or None, got {table_z!r}")
        table_z = float(v[:, 2].min()) if v.size and v.shape[1] == 3 else None
    text = _shapegrasp.plan(v, f, hand=_path(hand), n=n, seed=seed, table_z=table_z)
    return grasps_from_json(text)


class DemoScene(NamedTuple):
    """The built-in demo scene (see :func:`demo_scene`)."""

    depth: np.ndarray
    """Simulated Kinect depth, uint16 (height, width), units of ``camera.depth_scale``."""
    camera: Camera
    """The robot-head camera."""
    centroid: np.ndarray
    """Area-weighted centroid of the true object's surface (world, metres), shape (3,)."""
    vertices: np.ndarray
    """The true object mesh's vertices, float32 (N, 3), world frame."""
    faces: np.ndarray
    """The true object mesh's triangles, uint32 (M, 3)."""


def demo_scene(category: str = "mug", seed: int = 0) -> DemoScene:
    """The built-in scene of ``shapegrasp demo``: a procedural object (box, can, bottle, bowl,
    mug, cup, plate, ellipsoid, cone, torus, banana, tool, superquadric) standing on a table at
    z = 0, seen by a simulated Kinect from a robot head's height. The shape, the view and the
    sensor noise follow ``seed``. Its depth is what ``demo`` writes as depth.png.
    """
    depth, camera, vertices, faces = _shapegrasp.demo_scene(category, seed)
    tri = vertices[faces].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centroid = (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()
    return DemoScene(depth, camera, centroid, vertices, faces)


def _path(p: PathLike) -> Optional[str]:
    return None if p is None else os.fspath(p)

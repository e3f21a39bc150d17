import numpy as np
import shapegrasp

scene = shapegrasp.demo_scene("mug", seed=0)  # uint16 depth (480, 640), camera, true centroid
pipeline = shapegrasp.Pipeline()  # the built-in models and hand (dlr_hand2), loaded once
grasps = pipeline.grasp(scene.depth, scene.camera, n=200, top=5, verify=True, pool=50, seed=0)
for g in grasps:  # best first; g.quaternion is [qx, qy, qz, qw]
    off = 1000 * np.linalg.norm(g.position - scene.centroid)
    print(f"quality {g.quality:.3f}  epsilon {g.epsilon:.3f}  palm {g.position.round(3)}  {off:.0f} mm from the mug")
print("seconds:", {k: round(v, 3) for k, v in grasps.timings.items()})

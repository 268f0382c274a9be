"""Pictures of executed grasps: MuJoCo's offscreen renderer where the machine has an OpenGL
(``MUJOCO_GL=egl`` or ``osmesa``), else the geoms drawn as point clouds with matplotlib.

:func:`grasp_picture` returns an RGB image and says which way it was made.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from synpipe.grasp.hands import SimHand
from synpipe.grasp.objects import GraspObject
from synpipe.grasp.simulate import GraspResult, SimParams, _compiled

__all__ = ["grasp_picture"]


def _camera(hand: SimHand, obj_pose: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Look at the object from the palmar side, a little distal and from the thumb's side."""
    R = hand.palm[:3, :3]
    view = R @ np.array([0.35, 0.45, -0.82])  # from the camera towards the object, reversed
    view /= np.linalg.norm(view)
    azimuth = float(np.degrees(np.arctan2(view[1], view[0])))
    elevation = float(np.degrees(np.arcsin(np.clip(view[2], -1, 1))))
    return obj_pose[:3, 3], 0.24, azimuth + 180.0, -elevation


def _mujoco_image(model: Any, data: Any, hand: SimHand, res: GraspResult, size: tuple[int, int]
                  ) -> np.ndarray:
    import mujoco

    r = mujoco.Renderer(model, size[1], size[0])
    try:
        cam = mujoco.MjvCamera()
        look, dist, az, el = _camera(hand, res.object_pose)
        cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = look, dist, az, el
        r.update_scene(data, camera=cam)
        return np.asarray(r.render()).copy()
    finally:
        r.close()


def _points(model: Any, data: Any, g: int, n: int = 300) -> np.ndarray:
    """Surface points of geom ``g`` in the world frame."""
    import mujoco

    m, d = model, data
    t = int(m.geom_type[g])
    size = np.asarray(m.geom_size[g])
    rng = np.random.default_rng(g)
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        mid = int(m.geom_dataid[g])
        a, k = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        local = np.asarray(m.mesh_vert[a:a + k])
        local = local[rng.choice(len(local), size=min(n, len(local)), replace=False)]
    else:
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        if t == mujoco.mjtGeom.mjGEOM_SPHERE:
            local = size[0] * u
        elif t == mujoco.mjtGeom.mjGEOM_BOX:
            local = u / np.abs(u).max(axis=1, keepdims=True) * size
        elif t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            z = rng.uniform(-size[1], size[1], n)
            ang = rng.uniform(0, 2 * np.pi, n)
            local = np.column_stack([size[0] * np.cos(ang), size[0] * np.sin(ang), z])
        else:
            return np.zeros((0, 3))
    R = np.asarray(d.geom_xmat[g]).reshape(3, 3)
    return local @ R.T + np.asarray(d.geom_xpos[g])


def _matplotlib_image(model: Any, data: Any, info: dict[str, Any], hand: SimHand,
                      res: GraspResult, size: tuple[int, int]) -> np.ndarray:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    R = hand.palm[:3, :3]
    c = res.object_pose[:3, 3]
    fig = plt.figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    ax = fig.add_subplot(projection="3d")
    og = int(info["object_geom"])
    for g in range(int(model.ngeom)):
        p = (_points(model, data, g) - c) @ R  # in the palm frame, centred on the object
        if len(p):
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=1.5, c="#d98c33" if g == og else "#6b7b8c",
                       alpha=0.9 if g == og else 0.35, linewidths=0)
    if len(res.contacts):
        q = (res.contacts[:, :3] - c) @ R
        ax.scatter(q[:, 0], q[:, 1], q[:, 2], s=14, c="#c0392b")
    lim = 0.07
    ax.set(xlim=(-lim, lim), ylim=(-lim, lim), zlim=(-lim, lim), xticks=[], yticks=[], zticks=[])
    ax.view_init(elev=-35, azim=-60)
    fig.tight_layout(pad=0)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
    plt.close(fig)
    return img


def grasp_picture(hand: SimHand, obj: GraspObject, res: GraspResult, params: SimParams | None = None,
                  size: tuple[int, int] = (320, 240)) -> tuple[np.ndarray, str]:
    """The final grasp of ``res`` as an RGB image (height, width, 3), and ``"mujoco"`` or
    ``"matplotlib"`` (how it was drawn)."""
    import mujoco

    model, info = _compiled(hand, obj, params or SimParams())
    data = mujoco.MjData(model)
    data.qpos[:] = res.qpos
    mujoco.mj_forward(model, data)
    if os.environ.get("SYNPIPE_NO_GL") != "1":
        try:
            return _mujoco_image(model, data, hand, res, size), "mujoco"
        except Exception:  # noqa: BLE001 - no OpenGL here (the renderer's many ways to fail): draw
            pass
    return _matplotlib_image(model, data, info, hand, res, size), "matplotlib"

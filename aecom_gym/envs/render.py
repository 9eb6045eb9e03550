"""Rendering of one world: offscreen frames (``rgb_array``) and MuJoCo's passive viewer."""

from __future__ import annotations

import os

import mujoco
import numpy as np


def add_markers(scene: mujoco.MjvScene, markers) -> None:
    """Append ``(mjtGeom type, size, pos, rgba)`` markers to a scene, as many as fit."""
    for geom_type, size, pos, rgba in markers:
        if scene.ngeom >= scene.maxgeom:
            return
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom_type, np.asarray(size, float),
                            np.asarray(pos, float), np.eye(3).ravel(),
                            np.asarray(rgba, np.float32))
        scene.ngeom += 1


# the view of ``follow_camera``: from the robot's right front, a little above it, near enough
# that the arm's bend shows (at the model's 45 degree fovy the frame is ~0.65 m tall there)
FOLLOW_DISTANCE = 0.8  # m from the point looked at
FOLLOW_AZIMUTH = 110.0  # deg, about world z from +x: looking towards +y, a little from the front
FOLLOW_ELEVATION = -20.0  # deg, looking down
FOLLOW_BELOW = 0.17  # m, the point looked at under the UAV's centre: about the arm's lower half
FOLLOW_SLACK = 0.03  # m the UAV moves before the camera follows it


def follow_camera(model: mujoco.MjModel, data: mujoco.MjData,
                  previous: np.ndarray | None = None) -> mujoco.MjvCamera:
    """A free camera that follows the UAV (its position only, as a ``trackcom`` camera does):
    it looks from ``FOLLOW_DISTANCE`` at the point ``FOLLOW_BELOW`` under the UAV's centre, so
    the UAV, the whole arm and the targets round the tip are in view wherever the robot flies.
    Given the ``previous`` frame's look-at point, it keeps it while the UAV stays within
    ``FOLLOW_SLACK`` of it: the ground stands still while the robot hovers (and GIFs stay
    small), and the camera trails the UAV by that much in flight."""
    lookat = data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "uav")].copy()
    lookat[2] -= FOLLOW_BELOW
    if previous is not None:
        gap = np.linalg.norm(lookat - previous)
        lookat = previous + max(0.0, 1.0 - FOLLOW_SLACK / max(gap, 1e-12)) * (lookat - previous)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance, cam.azimuth, cam.elevation = FOLLOW_DISTANCE, FOLLOW_AZIMUTH, FOLLOW_ELEVATION
    return cam


def frame(renderer: mujoco.Renderer, data: mujoco.MjData, markers) -> np.ndarray:
    """An (H, W, 3) uint8 frame from ``follow_camera``, with the markers. The renderer keeps the
    camera's look-at point from frame to frame (``data.time`` 0, a reset, starts afresh)."""
    previous = getattr(renderer, "_aecom_lookat", None)
    cam = follow_camera(renderer.model, data, None if data.time == 0 else previous)
    renderer._aecom_lookat = np.array(cam.lookat)
    renderer.update_scene(data, camera=cam)
    add_markers(renderer.scene, markers)
    return renderer.render()


def human(model: mujoco.MjModel, data: mujoco.MjData, markers, viewer):
    """Show ``data`` in MuJoCo's passive viewer (opened on first use); returns the viewer."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); "
                           "use render_mode='rgb_array' with MUJOCO_GL=egl for headless runs")
    if viewer is None:
        import mujoco.viewer

        viewer = mujoco.viewer.launch_passive(model, data)
    with viewer.lock():
        viewer.user_scn.ngeom = 0
        add_markers(viewer.user_scn, markers)
    viewer.sync()
    return viewer

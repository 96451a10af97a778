"""Wrist cameras: a wide-angle RgbdSensor on each tool, rendered headless by Drake's VTK."""

from __future__ import annotations

from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams, Rgba, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraConfig, RgbdSensor, RgbdSensorDiscrete

from acp_drake.config import WristCameraConfig
from acp_drake.station.models import TOOL_MODEL_NAMES, tool_model_name

RENDERER = "vtk"


def camera_mount_pose(mount: list[float]) -> RigidTransform:
    """X_TC, the camera frame on the tool body, from WristCameraConfig.mount (x, y, z [m],
    roll, pitch, yaw [rad])."""
    x, y, z, roll, pitch, yaw = (float(v) for v in mount)
    return RigidTransform(RollPitchYaw(roll, pitch, yaw), [x, y, z])


def wrist_camera_config(name: str, *, width: int, height: int, fov_deg: float,
                        fps: float) -> CameraConfig:
    """Drake's CameraConfig of a wrist camera. The paper's fisheye sees about 150 degrees; a
    pinhole with a vertical field of view of 90 degrees or more stands in for it."""
    config = CameraConfig()
    config.name = name
    config.width, config.height = int(width), int(height)
    config.focal = CameraConfig.FovDegrees(y=float(fov_deg))
    config.fps = float(fps)
    config.renderer_name = RENDERER
    config.clipping_near = 0.005
    config.z_near = 0.01
    config.background = Rgba(0.85, 0.85, 0.88, 1.0)
    return config


def add_wrist_camera(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph,
                     tool_body_name: str, tool_model_name: str,
                     config: CameraConfig, X_TC: RigidTransform) -> RgbdSensorDiscrete:
    """An RgbdSensor fixed on the tool at X_TC, its images sampled and held at config.fps."""
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    body = plant.GetBodyByName(tool_body_name, plant.GetModelInstanceByName(tool_model_name))
    color, depth = config.MakeCameras()
    sensor = RgbdSensor(plant.GetBodyFrameIdOrThrow(body.index()), X_TC, color, depth)
    camera = builder.AddNamedSystem(config.name, RgbdSensorDiscrete(
        sensor, 1.0 / config.fps, render_label_image=False))
    builder.Connect(scene_graph.get_query_output_port(), camera.query_object_input_port())
    return camera


def add_wrist_cameras(builder: DiagramBuilder, station,
                      camera: WristCameraConfig) -> list[RgbdSensorDiscrete]:
    """A wrist camera on every arm's tool; none when the task's cameras are disabled."""
    if not camera.enabled:
        return []
    cameras = []
    for arm in station.arms:
        config = wrist_camera_config(f"{arm.config.name}_wrist_camera",
                                     width=camera.size[0], height=camera.size[1],
                                     fov_deg=camera.fov_deg, fps=camera.fps)
        cameras.append(add_wrist_camera(builder, station.plant, station.scene_graph,
                                        TOOL_MODEL_NAMES[arm.config.tool],
                                        tool_model_name(arm.config), config,
                                        camera_mount_pose(camera.mount)))
    return cameras

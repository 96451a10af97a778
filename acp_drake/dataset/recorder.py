"""Records a teacher episode: loggers on the teacher diagram, and one simulated episode to an
in-memory Episode.

The diagram is the one `run --policy teacher` builds (the task's build_*_episode on a
DiagramBuilder), plus, per arm: VectorLogSinks of the measured TCP pose, the admittance
controller's commanded pose and the teacher's hand wrench at the controller's rate, one of the
sensor's compensated tool-frame wrench at the sensor's rate; and a CameraFrameRecorder that
copies every wrist camera's frame as the camera produces it.
"""

from __future__ import annotations

import dataclasses as dc
import time
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.framework import Context, DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink
from pydrake.systems.sensors import ImageRgba8U

from acp_drake.config import Scenario
from acp_drake.dataset.metadata import describe_objects
from acp_drake.dataset.provenance import code_version
from acp_drake.dataset.streams import ArmStreams, CameraStreams, Episode
from acp_drake.errors import UserError
from acp_drake.machine import machine_record
from acp_drake.run import summarize
from acp_drake.tasks.episode_simulator import episode_simulator
from acp_drake.tasks.flip_episode import FlipEpisode, build_flip_episode
from acp_drake.tasks.wipe_episode import WipeEpisode, build_wipe_episode


class CameraFrameRecorder(LeafSystem):
    """Copies each camera's RGB image once per camera period, `lag` seconds after the camera
    samples (so the RgbdSensorDiscrete's held image is the frame rendered at the sample time),
    and stamps it with that sample time. One recorder records one simulation."""

    def __init__(self, n_cameras: int, period: float, lag: float) -> None:
        super().__init__()
        self._ports = [self.DeclareAbstractInputPort(f"rgb{i}", AbstractValue.Make(ImageRgba8U()))
                       for i in range(n_cameras)]
        self._lag = lag
        self._frames: list[list[np.ndarray]] = [[] for _ in range(n_cameras)]
        self._times: list[float] = []
        self.DeclarePeriodicPublishEvent(period, lag, self._capture)

    def _capture(self, context: Context) -> EventStatus:
        self._times.append(context.get_time() - self._lag)
        for port, frames in zip(self._ports, self._frames, strict=True):
            frames.append(np.array(port.Eval(context).data[..., :3]))
        return EventStatus.Succeeded()

    def streams(self) -> list[CameraStreams]:
        """The recorded frames of every camera."""
        times = np.asarray(self._times, dtype=np.float64)
        return [CameraStreams(time=times.copy(), rgb=np.stack(frames).astype(np.uint8))
                for frames in self._frames]


@dc.dataclass
class _ArmLoggers:
    pose: VectorLogSink
    command_pose: VectorLogSink
    hand_wrench: VectorLogSink
    wrench: VectorLogSink


class EpisodeRecorder:
    """The loggers of one teacher episode's diagram; `streams(context)` reads them."""

    def __init__(self, builder: DiagramBuilder, episode: WipeEpisode | FlipEpisode) -> None:
        self._arms = []
        for arm in episode.station.arms:
            name = arm.config.name
            hand = f"{name}_teacher_hand"
            if not builder.HasSubsystemNamed(hand):
                raise UserError(f"arm {name!r} has no teacher hand: collect records teacher "
                                "episodes only")
            period = arm.config.admittance.period
            tcp = builder.GetSubsystemByName(f"{name}_tcp_pose").get_output_port()
            self._arms.append(_ArmLoggers(
                pose=LogVectorOutput(tcp, builder, period),
                command_pose=LogVectorOutput(arm.admittance.GetOutputPort("commanded_pose"),
                                             builder, period),
                hand_wrench=LogVectorOutput(builder.GetSubsystemByName(hand).GetOutputPort(
                    "hand_wrench"), builder, period),
                wrench=LogVectorOutput(arm.sensor.GetOutputPort("wrench"), builder,
                                       arm.sensor.period)))
        cameras = episode.cameras
        if not cameras:
            raise UserError("collect needs the wrist cameras (the policy's image input): "
                            "the task's camera.enabled is false")
        camera = getattr(episode.scenario, episode.scenario.task).camera
        lag = min(episode.scenario.plant_config.time_step, 0.5 / camera.fps)
        self._cameras = builder.AddNamedSystem("dataset_camera_recorder", CameraFrameRecorder(
            len(cameras), 1.0 / camera.fps, lag))
        for i, c in enumerate(cameras):
            builder.Connect(c.color_image_output_port(), self._cameras.get_input_port(i))

    def streams(self, context: Context) -> tuple[list[ArmStreams], list[CameraStreams]]:
        """Every arm's and camera's recording so far."""
        arms = []
        for loggers in self._arms:
            logs = {key: getattr(loggers, key).FindLog(context)
                    for key in ("pose", "command_pose", "hand_wrench", "wrench")}
            arms.append(ArmStreams(
                time=logs["pose"].sample_times().copy(),
                pose=logs["pose"].data().T.copy(),
                command_pose=logs["command_pose"].data().T.copy(),
                hand_wrench=logs["hand_wrench"].data().T.copy(),
                wrench_time=logs["wrench"].sample_times().copy(),
                wrench=logs["wrench"].data().T.copy()))
        return arms, self._cameras.streams()


def simulate_episode(scenario: Scenario, workdir: Path) -> Episode:
    """Build the teacher diagram of `scenario` with recorders, simulate it for its duration
    (seeded as `run` does) and return the recorded episode with its attributes."""
    scenario_yaml = yaml_dump_typed(scenario)  # before the builders switch to teaching mode
    builder = DiagramBuilder()
    build = build_wipe_episode if scenario.task == "wipe" else build_flip_episode
    episode = build(builder, scenario, workdir)
    recorder = EpisodeRecorder(builder, episode)
    diagram = builder.Build()
    simulator = episode_simulator(scenario, diagram, episode)  # ends once the teacher is done
    context = simulator.get_mutable_context()
    wall_start = time.perf_counter()
    simulator.AdvanceTo(scenario.simulation_duration)
    summary = summarize(scenario, episode.station, diagram, context,
                        time.perf_counter() - wall_start)
    metrics = episode.summarize(context)
    summary.update(metrics)
    arms, cameras = recorder.streams(context)
    camera = getattr(scenario, scenario.task).camera
    arm0 = scenario.arms[0]
    attrs = {
        "task": scenario.task,
        "scenario": metrics["scenario"],
        "seed": scenario.random_seed,
        "success": bool(metrics["success"]),
        "metrics": metrics,
        "summary": summary,
        "n_arms": len(arms),
        "duration_s": context.get_time(),
        "robot_rate_hz": 1.0 / arm0.admittance.period,
        "wrench_rate_hz": 1.0 / arm0.sensor.period,
        "camera_fps": camera.fps,
        "camera_size": list(camera.size),
        "camera_fov_deg": camera.fov_deg,
        "camera_mount": [float(v) for v in camera.mount],
        "objects": describe_objects(episode),
        "code_version": code_version(),
        "machine": machine_record(),
        "arm_names": [arm.config.name for arm in episode.station.arms],
        "scenario_yaml": scenario_yaml,
    }
    return Episode(attrs=attrs, arms=arms, cameras=cameras)

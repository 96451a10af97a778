"""Wiring a policy into a station diagram: force encoders, the PolicySystem, and per arm the
station's decoding (ComplianceDecoder) into the admittance controller."""

from __future__ import annotations

import dataclasses as dc

from pydrake.systems.framework import DiagramBuilder

from acp_drake.learning.spectrogram import SpectrogramConfig
from acp_drake.systems.compliance_decoder import ComplianceDecoder
from acp_drake.systems.policy_system import PolicySystem
from acp_drake.systems.spectrogram_encoder import SpectrogramEncoder


@dc.dataclass
class PolicyWiring:
    """Handles of the systems `add_policy_system` added."""

    policy: PolicySystem
    decoders: list[ComplianceDecoder]
    spectrograms: list[SpectrogramEncoder]


def add_policy_system(builder: DiagramBuilder, station, cameras: list, system: PolicySystem,
                      spectrogram: SpectrogramConfig | None = None) -> PolicyWiring:
    """Adds `system` and connects it: camera c's color_image, each arm's TcpPose output and
    force (a SpectrogramEncoder on the sensor's wrench_buffer, or the buffer itself), and its
    outputs through a ComplianceDecoder (k_high: the arm's in system.decoder_k_highs) into the
    arm's admittance controller (target_pose, stiffness). Arm names must match the station's."""
    builder.AddNamedSystem("policy", system)
    spectrogram = SpectrogramConfig() if spectrogram is None else spectrogram
    decoders, encoders = [], []
    for arm, name, k_high in zip(station.arms, system.arm_names, system.decoder_k_highs,
                                 strict=True):
        if arm.config.name != name:
            raise ValueError(f"the policy's arm {name!r} is not the station's "
                             f"{arm.config.name!r}")
        tcp = builder.GetSubsystemByName(f"{name}_tcp_pose")
        builder.Connect(tcp.get_output_port(), system.GetInputPort(f"{name}_pose"))
        if system.force_input != "none":
            rate = 1.0 / arm.sensor.period
            if abs(rate - spectrogram.sample_rate) > 1e-6:
                raise ValueError(f"arm {name!r}: the sensor samples at {rate:g} Hz, the policy "
                                 f"was trained on {spectrogram.sample_rate:g} Hz")
            buffer = arm.sensor.GetOutputPort("wrench_buffer")
            if system.force_input == "spectrogram":
                encoder = builder.AddNamedSystem(f"{name}_spectrogram", SpectrogramEncoder(
                    spectrogram, buffer_size=arm.sensor.buffer_size))
                builder.Connect(buffer, encoder.GetInputPort("wrench_buffer"))
                buffer = encoder.GetOutputPort("spectrogram")
                encoders.append(encoder)
            builder.Connect(buffer, system.GetInputPort(f"{name}_force"))
        decoder = builder.AddNamedSystem(f"{name}_decoder",
                                         ComplianceDecoder(k_high=k_high))
        for port in ("reference_pose", "virtual_target", "stiffness_k"):
            builder.Connect(system.GetOutputPort(f"{name}_{port}"), decoder.GetInputPort(port))
        builder.Connect(decoder.GetOutputPort("target_pose"),
                        arm.admittance.GetInputPort("target_pose"))
        builder.Connect(decoder.GetOutputPort("stiffness"),
                        arm.admittance.GetInputPort("stiffness"))
        decoders.append(decoder)
    for camera, name in zip(cameras, system.camera_names, strict=False):
        builder.Connect(camera.color_image_output_port(),
                        system.GetInputPort(f"{name}_color_image"))
    return PolicyWiring(policy=system, decoders=decoders, spectrograms=encoders)


def policy_camera_config(camera, policy):
    """The task's wrist-camera config made to match what `policy` was trained on: enabled, its
    image size (config [h, w] -> camera [w, h]), field of view, mount and observation rate."""
    h, w = policy.config.image_size
    return dc.replace(camera, enabled=True, size=[int(w), int(h)], fps=1.0 / policy.config.obs_dt,
                      fov_deg=float(policy.config.camera_fov_deg),
                      mount=[float(v) for v in policy.config.camera_mount])


def attach_policy(builder: DiagramBuilder, station, cameras: list, policy,
                  seed: int | None = None) -> PolicyWiring:
    """A PolicySystem for a loaded ACPPolicy, wired into the station's arms and cameras; `seed`
    (the episode's) seeds its sampling noise. Its spectrograms are computed as in training."""
    system = PolicySystem.from_policy(policy, arm_names=[a.config.name for a in station.arms],
                                      seed=seed)
    return add_policy_system(builder, station, cameras, system,
                             spectrogram=policy.config.spectrogram)

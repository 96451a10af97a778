"""The PolicySystem in a diagram: it observes at 10 Hz, executes a plan, re-plans at the
configured step from where the last plan had got to, interpolates poses and holds stiffness in
between; a trained-policy instance drives the station through the decoder, and the baselines
come out with their uniform stiffness."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource
from pydrake.systems.sensors import ImageRgba8U

from acp_drake.config import WristCameraConfig
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.deploy import policy_camera_config
from acp_drake.systems.compliance_decoder import ComplianceDecoder
from acp_drake.systems.policy_system import PolicySystem
from acp_drake.systems.spectrogram_encoder import SpectrogramEncoder
from tests.policy_data import tiny_config

SPEED = 0.1  # the fake world's tool moves along x at this speed [m/s]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class FakeWorld(LeafSystem):
    """A tool pose moving along x, and a camera image whose pixels count the 0.1 s ticks."""

    def __init__(self, size: int = 32) -> None:
        super().__init__()
        self._size = size
        self.DeclareVectorOutputPort("pose", 7, self._pose, {self.time_ticket()})
        self.DeclareAbstractOutputPort("image", lambda: AbstractValue.Make(
            ImageRgba8U(size, size)), self._image, {self.time_ticket()})

    def _pose(self, context, output: BasicVector) -> None:
        output.SetFromVector([0.5 + SPEED * context.get_time(), 0, 0.2, 0, 1, 0, 0])

    def _image(self, context, output) -> None:
        image = ImageRgba8U(self._size, self._size)
        image.mutable_data[:] = int(round(10 * context.get_time()))
        output.set_value(image)


class Recorder:
    """Passes predict_action through to `policy` and keeps the observations."""

    def __init__(self, policy) -> None:
        self.policy, self.config, self.observations = policy, policy.config, []

    def predict_action(self, obs: dict) -> dict:
        self.observations.append(obs)
        return self.policy.predict_action(obs)


class FakePolicy:
    """Waypoint j: the observed pose moved 1 cm per waypoint along x; the virtual target 1 cm
    below it; k = 100 j."""

    def __init__(self, horizon: int = 16) -> None:
        self.horizon = horizon
        self.observations = []

    def predict_action(self, obs: dict) -> dict:
        self.observations.append(obs)
        pose = obs["poses"][:, -1]
        j = np.arange(1, self.horizon + 1)
        ref = np.repeat(pose[:, None], self.horizon, axis=1)
        ref[..., 0] += 0.01 * j
        virt = ref.copy()
        virt[..., 2] -= 0.01
        return {"reference_pose": ref, "virtual_target": virt,
                "stiffness": np.tile(100.0 * j, (pose.shape[0], 1))}


def build(system: PolicySystem, force_size: int):
    builder = DiagramBuilder()
    builder.AddSystem(system)
    world = builder.AddSystem(FakeWorld())
    builder.Connect(world.GetOutputPort("pose"), system.GetInputPort("arm_pose"))
    builder.Connect(world.GetOutputPort("image"), system.GetInputPort("arm_color_image"))
    force = builder.AddSystem(ConstantVectorSource(np.zeros(force_size)))
    if force_size == 6000:  # the sensor's raw buffer, through the spectrogram system
        encoder = builder.AddSystem(SpectrogramEncoder())
        builder.Connect(force.get_output_port(), encoder.get_input_port())
        force = encoder
    builder.Connect(force.get_output_port(), system.GetInputPort("arm_force"))
    decoder = builder.AddSystem(ComplianceDecoder(k_high=system.decoder_k_highs[0]))
    for port in ("reference_pose", "virtual_target", "stiffness_k"):
        builder.Connect(system.GetOutputPort(f"arm_{port}"), decoder.GetInputPort(port))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    return simulator, diagram, decoder


def outputs(system, simulator, t: float) -> dict:
    simulator.AdvanceTo(t)
    context = system.GetMyContextFromRoot(simulator.get_context())
    return {p: system.GetOutputPort(f"arm_{p}").Eval(context) for p in
            ("reference_pose", "virtual_target", "stiffness_k")} | {
        "plans": int(system.GetOutputPort("plan_count").Eval(context)[0])}


def test_executes_a_plan_and_replans_at_the_configured_step():
    fake = FakePolicy()
    system = PolicySystem(fake, arm_names=["arm"], execute_steps=5, image_size=(32, 32),
                          tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    out = outputs(system, simulator, 0.05)  # half-way to the first waypoint
    assert out["plans"] == 1
    assert out["reference_pose"][0] == pytest.approx(0.5 + 0.005)
    assert out["virtual_target"][2] == pytest.approx(0.2 - 0.005)
    assert out["stiffness_k"][0] == 100.0  # the k of the waypoint being approached
    out = outputs(system, simulator, 0.25)
    assert out["reference_pose"][0] == pytest.approx(0.5 + 0.025)
    assert out["stiffness_k"][0] == 300.0
    out = outputs(system, simulator, 0.45)
    assert out["plans"] == 1 and out["reference_pose"][0] == pytest.approx(0.545)
    # At 0.5 s (5 waypoints) it re-plans from the waypoint it reached (0.55), towards the new
    # plan's first waypoint: the pose observed at 0.5 s (0.55) + 1 cm.
    out = outputs(system, simulator, 0.55)
    assert out["plans"] == 2
    assert out["reference_pose"][0] == pytest.approx(0.5 * (0.55 + 0.56))
    out = outputs(system, simulator, 1.62)
    assert out["plans"] == 4  # 0, 0.5, 1.0 and 1.5 s
    assert len(fake.observations) == 4
    # The observation history, oldest first: poses at t - 0.2, t - 0.1, t; frames t - 0.1, t.
    obs = fake.observations[1]
    assert np.allclose(obs["poses"][0, :, 0], 0.5 + SPEED * np.array([0.3, 0.4, 0.5]))
    assert obs["images"].shape == (1, 2, 32, 32, 3)
    assert list(obs["images"][0, :, 0, 0, 0]) == [4, 5]
    assert obs["force"].shape == (1, 6, 30, 17)
    first = fake.observations[0]  # at the start the history is the first observation
    assert np.allclose(first["poses"][0, :, 0], 0.5)


def test_a_replan_sees_what_the_replaced_plan_still_commands():
    fake = FakePolicy()
    system = PolicySystem(fake, arm_names=["arm"], execute_steps=5, image_size=(32, 32),
                          tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    outputs(system, simulator, 1.05)  # plans at 0, 0.5 and 1.0 s
    assert "previous_plan" not in fake.observations[0]
    previous = fake.observations[1]["previous_plan"]
    # The first plan, made at 0 s from x = 0.5, has waypoint j at 0.5 + 0.01 j and 0.1 j s:
    # the re-plan at 0.5 s gets its waypoints 6..16, at the new plan's times 0.6..1.6 s.
    assert previous["reference_pose"].shape == previous["virtual_target"].shape == (1, 11, 7)
    assert np.allclose(previous["reference_pose"][0, :, 0], 0.5 + 0.01 * np.arange(6, 17))
    assert np.allclose(previous["virtual_target"][0, :, 2], 0.19)
    # The second plan starts at the command it took over (0.55) and adds its own waypoints
    # from the pose observed at 0.5 s (0.55 + 0.01 j).
    again = fake.observations[2]["previous_plan"]["reference_pose"]
    assert np.allclose(again[0, :, 0], 0.55 + 0.01 * np.arange(6, 17))


def test_a_strided_image_history_keeps_every_tick_and_shows_every_stride_th():
    fake = FakePolicy()
    system = PolicySystem(fake, arm_names=["arm"], execute_steps=4, image_size=(32, 32),
                          n_obs_images=3, image_stride=3, tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    outputs(system, simulator, 1.25)  # plans at 0, 0.4, 0.8 and 1.2 s
    frames = [list(obs["images"][0, :, 0, 0, 0]) for obs in fake.observations]
    # Before the history fills, the first frame stands in for the older ones (as in training).
    assert frames == [[0, 0, 0], [0, 1, 4], [2, 5, 8], [6, 9, 12]]
    with pytest.raises(ValueError, match="image_stride"):
        PolicySystem(fake, arm_names=["arm"], image_stride=0)


def test_continuous_at_every_replan_and_waypoints_on_the_tick():
    system = PolicySystem(FakePolicy(), arm_names=["arm"], execute_steps=3, image_size=(32, 32),
                          tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    times = np.arange(0.0, 1.0, 0.002)
    xs = [outputs(system, simulator, t)["reference_pose"][0] for t in times]
    assert np.max(np.abs(np.diff(xs))) < 0.01 * 0.002 / 0.1 + 1e-9  # no jumps anywhere
    on_tick = [outputs(system, simulator, t)["reference_pose"][0] for t in (1.1, 1.2)]
    assert np.allclose(on_tick, [0.5 + SPEED * 0.9 + 0.02, 0.5 + SPEED * 0.9 + 0.03])


class AlternatingPolicy(FakePolicy):
    """As FakePolicy, but k is 200 N/m in the odd plans and 2000 N/m in the even ones, and the
    virtual target 3 cm (odd) or 2 mm (even) below the reference."""

    def predict_action(self, obs: dict) -> dict:
        plan = super().predict_action(obs)
        odd = len(self.observations) % 2 == 1
        plan["stiffness"][:] = 200.0 if odd else 2000.0
        plan["virtual_target"][..., 2] = plan["reference_pose"][..., 2] - (0.03 if odd else 0.002)
        return plan


def test_pose_interpolation_holds_k_and_spikes_the_force_at_a_switch():
    system = PolicySystem(AlternatingPolicy(), arm_names=["arm"], execute_steps=5,
                          image_size=(32, 32), tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    outputs(system, simulator, 0.45)
    out = outputs(system, simulator, 0.55)  # half-way to the new plan's first waypoint
    assert out["stiffness_k"][0] == 2000.0
    force = 2000.0 * (out["reference_pose"][2] - out["virtual_target"][2])
    assert force == pytest.approx(2000.0 * 0.5 * (0.03 + 0.002))  # 32 N, both waypoints <= 6 N


def test_crossfade_and_force_interpolation_keep_k_and_force_between_the_plans():
    system = PolicySystem(AlternatingPolicy(), arm_names=["arm"], execute_steps=5,
                          crossfade_steps=3, waypoint_interpolation="force",
                          image_size=(32, 32), tick_offset=0.0)
    simulator, _, _ = build(system, 6 * 30 * 17)
    assert outputs(system, simulator, 0.45)["stiffness_k"][0] == pytest.approx(200.0)
    ks, forces = [], []
    times = np.round(np.arange(0.51, 1.0, 0.01), 3)  # to the new plan's waypoint 5
    for t in times:
        out = outputs(system, simulator, t)
        assert out["plans"] == 2
        ks.append(out["stiffness_k"][0])
        forces.append(ks[-1] * (out["reference_pose"][2] - out["virtual_target"][2]))
    on_waypoints = np.array(ks)[np.isin(times, [0.6, 0.7, 0.8, 0.9])]  # waypoints 1..4
    w = np.array([0.25, 0.5, 0.75, 1.0])
    assert np.allclose(on_waypoints, np.exp((1 - w) * np.log(200.0) + w * np.log(2000.0)))
    assert ks[-1] == pytest.approx(2000.0)  # the new plan's own from waypoint 4 on
    assert np.all(np.diff(ks) >= -1e-9)  # k rises steadily, never steps
    # The force goes from 6 N to 4 N and never leaves that range.
    assert max(forces) < 6.0 + 1e-6 and min(forces) > 4.0 - 1e-6
    with pytest.raises(ValueError, match="crossfade_steps"):
        PolicySystem(FakePolicy(), arm_names=["arm"], crossfade_steps=17)
    with pytest.raises(ValueError, match="waypoint_interpolation"):
        PolicySystem(FakePolicy(), arm_names=["arm"], waypoint_interpolation="cubic")


@pytest.mark.parametrize("variant,k", [("stiff", 5000.0), ("compliant", 500.0), ("acp", None)])
def test_trained_policy_instance_in_the_diagram_and_baseline_stiffness(variant, k):
    config = tiny_config(variant, "flip")
    policy = ACPPolicy(config).eval()
    system = PolicySystem.from_policy(policy, arm_names=["arm"], execute_steps=4)
    assert system.force_input == "spectrogram" and system.decoder_k_highs == [k or 5000.0]
    simulator, diagram, decoder = build(system, 6000)
    for t in (0.05, 0.33, 0.61):
        simulator.AdvanceTo(t)
        K = decoder.GetOutputPort("stiffness").Eval(
            decoder.GetMyContextFromRoot(simulator.get_context())).reshape(3, 3)
        if k is not None:
            assert np.allclose(K, k * np.eye(3))
        else:
            assert np.allclose(K, K.T) and np.all(np.linalg.eigvalsh(K) >= -1e-9)
    context = system.GetMyContextFromRoot(simulator.get_context())
    assert system.GetOutputPort("plan_count").Eval(context)[0] == 2  # at 0.001 and 0.401 s


def test_policy_drives_the_station_through_the_decoder(wipe_scenario):
    from acp_drake.config import WristCameraConfig
    from acp_drake.policy.deploy import add_policy_system
    from acp_drake.station.cameras import add_wrist_cameras
    from acp_drake.station.station import add_station

    config = tiny_config("acp", "flip")
    policy = ACPPolicy(config).eval()
    # Tiny ranges: an untrained policy's waypoints stay within millimetres of the tool.
    policy.normalizer.fit(np.random.default_rng(0).uniform(-1e-3, 1e-3, (10, 16, 19)) +
                          np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 3000],
                          np.zeros((10, 36)))
    builder = DiagramBuilder()
    station = add_station(builder, wipe_scenario)
    cameras = add_wrist_cameras(builder, station, WristCameraConfig(size=[32, 32]))
    names = [arm.config.name for arm in station.arms]
    recorder = Recorder(policy)
    wiring = add_policy_system(builder, station, cameras,
                               PolicySystem.from_policy(recorder, arm_names=names))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.25)
    context = wiring.policy.GetMyContextFromRoot(simulator.get_context())
    assert wiring.policy.GetOutputPort("plan_count").Eval(context)[0] == 1
    target = wiring.decoders[0].GetOutputPort("target_pose").Eval(
        wiring.decoders[0].GetMyContextFromRoot(simulator.get_context()))
    start = station.arms[0].X_WT0.translation()
    assert np.linalg.norm(target[:3] - start) < 0.02
    # The first tick, 1 ms after the camera's first capture, sees that frame (not a blank).
    assert recorder.observations[0]["images"].mean() > 10


@pytest.mark.parametrize("n_samples", [1000, 250])
def test_a_deployed_policy_sees_the_spectrogram_it_was_trained_on(wipe_scenario, n_samples):
    """The encoders take the policy's spectrogram settings, and the policy's force port the
    shape they give (a shorter window has fewer frames)."""
    import dataclasses as dc

    from acp_drake.learning.spectrogram import SpectrogramConfig, spectrogram_shape
    from acp_drake.policy.deploy import attach_policy
    from acp_drake.station.cameras import add_wrist_cameras
    from acp_drake.station.station import add_station

    spectrogram = SpectrogramConfig(signed_dc=True, n_samples=n_samples)
    config = tiny_config("acp", "flip", spectrogram=spectrogram)
    builder = DiagramBuilder()
    station = add_station(builder, wipe_scenario)
    cameras = add_wrist_cameras(builder, station, WristCameraConfig(size=[32, 32]))
    wiring = attach_policy(builder, station, cameras, ACPPolicy(config).eval(), seed=0)
    assert [dc.asdict(e.config) for e in wiring.spectrograms] == (
        [dc.asdict(spectrogram)] * len(station.arms))
    size = int(np.prod(spectrogram_shape(spectrogram)))
    assert size == 6 * 30 * (17 if n_samples == 1000 else 3)
    for arm in station.arms:
        assert wiring.policy.GetInputPort(f"{arm.config.name}_force").size() == size


def test_an_fft_conv_policy_reads_the_sensors_buffer_and_plans(wipe_scenario):
    """fft_conv takes each arm's raw wrench buffer (no SpectrogramEncoder) and computes both
    of its inputs from it in the policy."""
    from acp_drake.policy.deploy import attach_policy
    from acp_drake.station.cameras import add_wrist_cameras
    from acp_drake.station.station import add_station

    config = tiny_config("acp", "flip", force_encoder="fft_conv")
    policy = ACPPolicy(config).eval()
    policy.normalizer.fit(np.random.default_rng(0).uniform(-1e-3, 1e-3, (10, 16, 19)) +
                          np.r_[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0, 3000],
                          np.zeros((10, 36)))
    recorder = Recorder(policy)
    builder = DiagramBuilder()
    station = add_station(builder, wipe_scenario)
    cameras = add_wrist_cameras(builder, station, WristCameraConfig(size=[32, 32]))
    wiring = attach_policy(builder, station, cameras, recorder, seed=0)
    assert wiring.spectrograms == [] and wiring.policy.force_input == "wrench_buffer"
    for arm in station.arms:
        assert wiring.policy.GetInputPort(f"{arm.config.name}_force").size() == (
            arm.sensor.buffer_size * 6)
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    simulator.AdvanceTo(0.05)
    assert len(recorder.observations) == 1
    assert recorder.observations[0]["force"].shape == (len(station.arms), 1000, 6)


def test_a_policy_runs_with_the_camera_it_was_trained_on():
    """The task's camera config is replaced by the policy's image size, rate, field of view
    and mount (a camera elsewhere on the tool would show the policy another picture)."""
    config = tiny_config(task="flip")
    config.camera_mount = [0.0, 0.06, 0.04, -0.64, 0.0, 0.0]
    config.camera_fov_deg = 120.0
    camera = policy_camera_config(WristCameraConfig(enabled=False), ACPPolicy(config))
    assert camera.enabled and camera.mount == config.camera_mount
    assert camera.fov_deg == 120.0 and camera.fps == pytest.approx(1.0 / config.obs_dt)
    assert camera.size == [config.image_size[1], config.image_size[0]]


def test_each_arm_is_executed_with_its_own_k_high():
    """`arm_k_high` gives each arm's ComplianceDecoder its stiffness across the compliant
    direction: before the first plan each arm holds its pose with that k in every direction."""
    from acp_drake.policy.deploy import attach_policy
    from acp_drake.station.cameras import add_wrist_cameras
    from acp_drake.station.station import add_station
    from tests.conftest import quiet_scenario

    config = tiny_config("acp", "wipe", arm_k_high=[1200.0, 4000.0])
    builder = DiagramBuilder()
    station = add_station(builder, quiet_scenario("wipe_bimanual.yaml"))
    cameras = add_wrist_cameras(builder, station, WristCameraConfig(size=[32, 32]))
    wiring = attach_policy(builder, station, cameras, ACPPolicy(config).eval(), seed=0)
    assert wiring.policy.decoder_k_highs == [1200.0, 4000.0]
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    root = simulator.get_context()
    for decoder, k in zip(wiring.decoders, (1200.0, 4000.0), strict=True):
        K = decoder.GetOutputPort("stiffness").Eval(decoder.GetMyContextFromRoot(root))
        np.testing.assert_allclose(np.reshape(K, (3, 3)), k * np.eye(3))


def test_a_k_high_per_arm_must_name_every_arm():
    policy = ACPPolicy(tiny_config("acp", "flip")).eval()
    with pytest.raises(ValueError, match="one value per arm"):
        PolicySystem(policy, arm_names=["arm"], decoder_k_high=[1000.0, 2000.0])

"""Training: a step lowers the loss, a tiny model overfits and DDIM reproduces its actions, a
checkpoint round trip gives identical actions, the dataset's samples line up in time, and the
`train` command (progress, validation, checkpoints, resume, plot, one-line errors)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch
import zarr

from acp_drake.dataset.layout import DEFAULT_CAMERA_FOV_DEG, DEFAULT_CAMERA_MOUNT
from acp_drake.errors import UserError
from acp_drake.machine import machine_record
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.actions import VIRTUAL_TARGET_ENCODINGS, absolute_pose, decode_actions
from acp_drake.policy.checkpoint import load_checkpoint, load_policy, save_checkpoint
from acp_drake.policy.dataset import fingerprint, load_dataset, open_store, store_layout
from acp_drake.policy.features import model_inputs
from acp_drake.train import build_config, main, warn_of_stray_episodes
from tests.policy_data import TINY_CONFIG, make_store, random_obs, tiny_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def make_batch(config, n: int, seed: int = 0, distinct_images: bool = False):
    """(batch of model inputs, list of raw observations) with random content."""
    rng = np.random.default_rng(seed)
    obs = [random_obs(config, rng) for _ in range(n)]
    if distinct_images:  # a flat colour per sample: random crops do not change it
        for i, o in enumerate(obs):
            o["images"][:] = 60 * i
    items = [model_inputs(o, config) for o in obs]
    return {k: torch.from_numpy(np.stack([i[k] for i in items])) for k in items[0]}, obs


def smooth_actions(n: int, horizon: int) -> np.ndarray:
    """n distinct, smooth 19-number action sequences (relative poses, k)."""
    s = np.linspace(0.0, 1.0, horizon)
    act = np.zeros((n, horizon, 19), np.float32)
    for i in range(n):
        act[i, :, 0] = 0.05 * np.sin(2 * np.pi * s + i)
        act[i, :, 1] = 0.03 * np.cos(np.pi * s + 2 * i)
        act[i, :, 2] = -0.02 * i * s
        act[i, :, 9:12] = act[i, :, 0:3]
        act[i, :, 11] -= 0.004 * i  # the virtual target below the reference
        act[i, :, [3, 7, 12, 16]] = 1.0  # identity rotations
        act[i, :, 18] = 5000.0 - 1200.0 * i
    return act


def test_a_training_step_lowers_the_loss_and_reaches_every_parameter():
    config = tiny_config("acp", "flip")
    batch, _ = make_batch(config, 4)
    batch["action"] = torch.from_numpy(smooth_actions(4, config.horizon))
    policy = ACPPolicy(config)
    policy.normalizer.fit(batch["action"].numpy(), batch["pose"].numpy(), batch["force"].numpy())
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)

    def fixed_loss() -> float:
        with torch.no_grad():
            policy.eval()
            return float(policy.compute_loss(batch, generator=torch.Generator().manual_seed(1)))

    before = fixed_loss()
    policy.train()
    for step in range(30):
        loss = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        if step == 0:
            assert all(p.grad is not None and torch.any(p.grad != 0)
                       for p in policy.parameters())
        optimizer.step()
    assert fixed_loss() < 0.9 * before


def test_tiny_model_overfits_and_ddim_reproduces_the_actions():
    # x0 ("sample") prediction: the same networks and DDIM loop as the paper's epsilon
    # prediction, but it memorises within a few hundred steps, which epsilon does not.
    config = tiny_config("acp_conv", "flip", horizon=8, execute_steps=4, num_inference_steps=8,
                         prediction_type="sample")
    batch, obs = make_batch(config, 4, distinct_images=True)
    actions = smooth_actions(4, config.horizon)
    batch["action"] = torch.from_numpy(actions)
    policy = ACPPolicy(config)
    policy.normalizer.fit(actions, batch["pose"].numpy(), batch["force"].numpy())
    optimizer = torch.optim.AdamW(policy.parameters(), lr=3e-3, weight_decay=0.0)
    for _ in range(250):
        loss = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.eval()
    sampled = policy.sample(batch, generator=torch.Generator().manual_seed(0))
    norm = policy.normalizer
    error = (norm.normalize("action", sampled) - norm.normalize("action", batch["action"])).abs()
    assert float(error.mean()) < 0.05 and float(error.max()) < 0.25
    # Through predict_action, in world coordinates: the stiffness and the waypoints.
    for i in range(4):
        out = policy.predict_action(obs[i], generator=torch.Generator().manual_seed(0))
        want = decode_actions(actions[i], obs[i]["poses"][0, -1],
                              encoding=config.virtual_target_encoding)
        assert np.allclose(out["stiffness"][0], want["stiffness"], atol=0.05 * 4800)
        assert np.allclose(out["reference_pose"][0, :, :3], want["reference_pose"][:, :3],
                           atol=0.01)  # [m]; the waypoints span 10 cm


def test_checkpoint_round_trip_gives_identical_actions(tmp_path):
    from diffusers.training_utils import EMAModel

    config = tiny_config("acp", "wipe")
    batch, obs = make_batch(config, 2)
    batch["action"] = torch.randn(2, config.horizon, config.action_dim)
    policy = ACPPolicy(config)
    policy.normalizer.fit(batch["action"].numpy(), batch["pose"].numpy(), batch["force"].numpy())
    ema = EMAModel(policy.parameters(), decay=0.9999, use_ema_warmup=True, power=0.75)
    optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    for _ in range(3):
        loss = policy.compute_loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        ema.step(policy.parameters())
    save_checkpoint(tmp_path / "final.pt", policy, ema=ema, final=True, epoch=1,
                    dataset={"fingerprint": "abc"})
    save_checkpoint(tmp_path / "resume.pt", policy, ema=ema, optimizer=optimizer, epoch=1)
    ema.store(policy.parameters())
    ema.copy_to(policy.parameters())  # what inference should use
    policy.eval()
    want = policy.predict_action(obs[0], generator=torch.Generator().manual_seed(3))
    for name in ("final.pt", "resume.pt"):
        loaded = load_policy(tmp_path / name)
        got = loaded.predict_action(obs[0], generator=torch.Generator().manual_seed(3))
        for key in want:
            assert np.array_equal(got[key], want[key]), (name, key)
    record = load_checkpoint(tmp_path / "final.pt")
    assert record["config"]["variant"] == "acp" and record["dataset"]["fingerprint"] == "abc"
    assert set(record["normalizer"]) >= {"action_scale", "pose_offset", "force_scale"}
    assert record["code_version"]["package"]
    assert record["machine"] == machine_record()


@pytest.mark.parametrize("encoding", VIRTUAL_TARGET_ENCODINGS)
def test_dataset_samples_line_up_in_time(tmp_path, encoding):
    store = make_store(tmp_path / "d.zarr", task="wipe", episodes=2, duration=2.0)
    config = tiny_config("acp", "wipe", train=tiny_config().train,
                         virtual_target_encoding=encoding)
    config.train.val_fraction = 0.5
    train, val, info = load_dataset(store, config, seed=0)
    assert len(info["train_episodes"]) == 1 and len(info["val_episodes"]) == 1
    assert len(train) == 20  # 0.0, 0.1, ..., 1.9 s
    item = train[7]  # t = 0.7 s
    assert train.sample_origin(7)[0] == 0
    assert np.isclose(train.sample_origin(7)[1], train.episodes[0].arms[0].time[0] + 0.7)
    assert item["image"].shape == (2, 2, 3, 32, 32) and item["image"].dtype == np.uint8
    assert item["force"].shape == (2, 6, 30, 17)
    assert item["action"].shape == (16, 38)
    episode = train.episodes[0]
    arm = episode.arms[1]
    i_t = round(0.7 / 0.002)
    decoded = decode_actions(item["action"][:, 19:], arm.pose[i_t],
                             encoding=config.virtual_target_encoding)
    for j in range(1, 13):  # waypoint j at t + 0.1 j (the episode ends at 1.998 s)
        k = round((0.7 + 0.1 * j) / 0.002)
        assert np.allclose(decoded["reference_pose"][j - 1, :3], arm.pose[k, :3], atol=1e-5)
        assert np.allclose(decoded["virtual_target"][j - 1, :3], arm.virtual_target[k, :3],
                           atol=1e-5)
        assert np.isclose(decoded["stiffness"][j - 1], arm.stiffness[k], rtol=1e-5)
    # The wrench window ends at t: the newest sample of the 1000 is the one stamped 0.7 s.
    window = train.raw_force(7)
    root = open_store(store)
    wrench = root[f"{episode.name}/robot1/wrench"][...]
    assert np.allclose(window[1, -1], wrench[700], atol=1e-5)
    assert np.allclose(window[1, :-701], 0.0)  # before the recording: zeros, as the sensor
    assert np.allclose(absolute_pose([0, 0, 0, 1, 0, 0, 0], arm.pose[i_t]), arm.pose[i_t])


def test_a_strided_image_history_reaches_back_to_the_first_frame(tmp_path):
    """image_stride 5 with 3 frames: t, t - 0.5 and t - 1.0 s, the first frame before 0 s."""
    store = make_store(tmp_path / "d.zarr", task="wipe", episodes=2, duration=2.0)
    config = tiny_config("stiff", "wipe", train=tiny_config().train, n_obs_images=3,
                         image_stride=5)
    config.train.val_fraction = 0.5
    train, _, _ = load_dataset(store, config, seed=0)
    rgb = train.episodes[0].camera_rgb[0]
    for i, want in ((0, [0, 0, 0]), (7, [0, 2, 7]), (15, [5, 10, 15])):
        got = np.moveaxis(train[i]["image"][0], 1, -1)  # camera 0, (T, H, W, 3)
        assert np.array_equal(got, rgb[want]), i


def test_the_fingerprint_follows_the_data_not_how_they_were_made(tmp_path):
    store = make_store(tmp_path / "demos.zarr", task="flip", episodes=2)
    names = ["episode_0000", "episode_0001"]

    def after(update: dict, episode: str | None = "episode_0000") -> str:
        root = zarr.open(store, mode="r+")
        (root[episode] if episode else root).attrs.update(update)
        return fingerprint(open_store(store), names)

    base = after({"summary": {"wall_time_s": 9.0, "peak_force_N": 5.0}})
    # the same data recollected by other code, at another speed, in another run or folder
    assert after({"code_version": "0.2.0+src.0", "collect": {"run": "x", "attempt": 3}}) == base
    assert after({"machine": {"cpu": "another", "cpu_capability": "AVX2"}}) == base
    assert after({"summary": {"wall_time_s": 1.0, "real_time_factor": 3.0,
                              "peak_force_N": 5.0}}) == base
    assert after({"labels": {"window_s": 1.0, "code_version": "other"}}) == base
    assert after({"collection": {"runs": {"y": {"scenario_file": "/a/b.yaml"}}}}, None) == base
    # another outcome, other labels, another seed: other data
    assert after({"summary": {"wall_time_s": 1.0, "peak_force_N": 5.5}}) != base
    assert after({"summary": {"wall_time_s": 1.0, "peak_force_N": 5.0}}) == base
    assert after({"labels": {"window_s": 0.5, "code_version": "other"}}) != base
    assert after({"labels": {"window_s": 1.0}, "seed": 7}, "episode_0001") != base


def run_train(capsys, *args) -> tuple[int, str]:
    """main(args) in-process: (exit status, stderr)."""
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


def test_train_command_checkpoints_resumes_and_plots(tmp_path, capsys):
    store = make_store(tmp_path / "demos.zarr", task="flip", episodes=3)
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    out = tmp_path / "run"
    common = ["--task", "flip", "--data", store, "--variant", "acp", "--out", out,
              "--config", config]
    code, err = run_train(capsys, *common, "--epochs", 1)
    assert code == 0, err
    assert "train acp" in err and "loss=" in err  # the progress bar
    first = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert first["epoch"] == 1 and first["optimizer"] is not None
    code, err = run_train(capsys, *common, "--epochs", 2, "--resume")
    assert code == 0, err
    assert "resuming" in err
    final = load_checkpoint(out / "policy.pt")
    assert final["epoch"] == 2 and len(final["history"]["train_loss"]) == 2
    assert all(v is not None for v in final["history"]["val_loss"])
    assert final["history"]["train_loss"][0] == first["history"]["train_loss"][0]
    assert final["config"]["variant"] == "acp" and final["config"]["n_arms"] == 1
    assert final["config"]["image_size"] == [32, 32]
    assert final["dataset"]["fingerprint"] == fingerprint(open_store(store),
                                                          ["episode_0000", "episode_0001",
                                                           "episode_0002"])
    assert final["dataset"]["val_episodes"] and final["normalizer"]
    assert final["code_version"]["package"]
    assert (out / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    policy = load_policy(out / "policy.pt")
    rng = np.random.default_rng(0)
    obs = random_obs(policy.config, rng)
    assert policy.predict_action(obs)["stiffness"].shape == (1, 16)
    code, err = run_train(capsys, *common, "--epochs", 2)  # would overwrite the run
    assert code == 2 and "--resume" in err and len(err.strip().splitlines()) == 1


def test_an_fft_conv_policy_trains_from_the_store_and_keeps_its_encoder(tmp_path, capsys):
    """The train command with force_encoder fft_conv: each sample carries the newest raw
    samples of its window beside the spectrogram, the normaliser is fitted on both, and the
    checkpoint reloads as fft_conv."""
    store = make_store(tmp_path / "demos.zarr", task="flip", episodes=3)
    config = tiny_config("acp", "flip", train=tiny_config().train, force_encoder="fft_conv")
    train, _, _ = load_dataset(store, config, seed=0)
    item = train[5]
    assert item["force"].shape == (1, 6, 30, 17)
    assert np.array_equal(item["force_recent"], train.raw_force(5)[:, -config.conv_samples:])
    assert train.force_samples(4, seed=0).keys() == {"force", "force_recent"}
    yaml_file = tmp_path / "tiny.yaml"
    yaml_file.write_text(TINY_CONFIG + "force_encoder: fft_conv\n")
    out = tmp_path / "run"
    code, err = run_train(capsys, "--task", "flip", "--data", store, "--variant", "acp",
                          "--out", out, "--config", yaml_file, "--epochs", 1)
    assert code == 0, err
    policy = load_policy(out / "policy.pt")
    assert policy.config.force_encoder == "fft_conv"
    std = 1.0 / policy.normalizer.force_recent_scale
    assert torch.all(std > 1e-3) and not torch.allclose(std, torch.ones_like(std))  # fitted
    obs = random_obs(policy.config, np.random.default_rng(0))
    assert policy.predict_action(obs)["stiffness"].shape == (1, 16)


def test_a_fine_tuning_starts_from_the_policy_and_keeps_its_normaliser(tmp_path, capsys):
    """--init-from: with no epochs the fine-tuned policy acts as its source; trained on other
    data it keeps the source's normaliser and names its source; another network is refused."""
    first = make_store(tmp_path / "first.zarr", task="flip", episodes=3)
    other = make_store(tmp_path / "other.zarr", task="flip", episodes=4, duration=3.0)
    config = tmp_path / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    common = ["--task", "flip", "--variant", "acp", "--config", config]
    code, err = run_train(capsys, *common, "--data", first, "--out", tmp_path / "a",
                          "--epochs", 1)
    assert code == 0, err
    source = tmp_path / "a" / "policy.pt"
    code, err = run_train(capsys, *common, "--data", other, "--out", tmp_path / "same",
                          "--epochs", 0, "--init-from", source)
    assert code == 0 and "fine-tuning" in err, err
    obs = random_obs(load_policy(source).config, np.random.default_rng(0))
    torch.manual_seed(0)
    expected = load_policy(source).predict_action(obs)["stiffness"]
    torch.manual_seed(0)
    got = load_policy(tmp_path / "same" / "policy.pt").predict_action(obs)["stiffness"]
    np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))
    code, err = run_train(capsys, *common, "--data", other, "--out", tmp_path / "tuned",
                          "--epochs", 1, "--init-from", source)
    assert code == 0, err
    tuned, before = load_checkpoint(tmp_path / "tuned" / "policy.pt"), load_checkpoint(source)
    assert tuned["normalizer"] == before["normalizer"]
    assert tuned["init_from"]["file"] == "policy.pt" and len(tuned["init_from"]["sha256"]) == 64
    assert tuned["dataset"]["fingerprint"] != before["dataset"]["fingerprint"]
    afresh = run_train(capsys, *common, "--data", other, "--out", tmp_path / "b", "--epochs", 0)
    assert afresh[0] == 0
    assert load_checkpoint(tmp_path / "b" / "policy.pt")["normalizer"] != before["normalizer"]
    config.write_text(TINY_CONFIG.replace("d_model: 32", "d_model: 16"))
    code, err = run_train(capsys, *common, "--data", other, "--out", tmp_path / "c",
                          "--epochs", 1, "--init-from", source)
    assert code == 2 and "differs from this run's in d_model" in err, err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("case", ["missing", "unlabelled", "variant", "config", "task"])
def test_train_command_bad_input_is_one_line_and_status_2(tmp_path, capsys, case):
    store = tmp_path / "demos.zarr"
    config = tmp_path / "c.yaml"
    config.write_text("unet: {down_dims: [16, 32]}\n")
    variant, task = "acp", "flip"
    if case == "unlabelled":
        make_store(store, episodes=2, labelled=False)
    elif case in ("variant", "config", "task"):
        make_store(store, episodes=1)
    if case == "variant":
        variant = "soft"
    if case == "config":
        config.write_text("unet: {widths: [16, 32]}\n")
    if case == "task":
        task = "wipe"
    code, err = run_train(capsys, "--task", task, "--data", store, "--variant", variant,
                          "--out", tmp_path / "run", "--config", config, "--epochs", 1)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    expected = {"missing": "not found", "unlabelled": "no compliance labels",
                "variant": "invalid choice", "config": "bad config", "task": "not 'wipe'"}
    assert expected[case] in err


def test_the_store_s_wrist_camera_becomes_the_policy_s(tmp_path):
    """train records the store's camera field of view and mount in the policy's configuration
    (a policy then runs with them); a store that does not name them had the defaults."""
    store = make_store(tmp_path / "demos.zarr", task="flip", episodes=2)
    layout = store_layout(zarr.open_group(str(store), mode="r"), "episode_0000")
    assert layout["camera_mount"] == list(DEFAULT_CAMERA_MOUNT)
    assert layout["camera_fov_deg"] == DEFAULT_CAMERA_FOV_DEG
    mount = [0.0, 0.06, 0.04, -0.64, 0.0, 0.0]
    zarr.open_group(str(store), mode="r+")["episode_0000"].attrs.update(
        {"camera_mount": mount, "camera_fov_deg": 120.0})
    layout = store_layout(zarr.open_group(str(store), mode="r"), "episode_0000")
    args = SimpleNamespace(config=None, task="flip", variant="acp", epochs=None)
    config = build_config(args, layout)
    assert config.camera_mount == mount and config.camera_fov_deg == 120.0


def test_episodes_recorded_with_another_camera_are_refused(tmp_path):
    """One policy runs with one camera: a store whose episodes used different mounts (two
    collection runs with different camera settings) cannot train it."""
    store = make_store(tmp_path / "demos.zarr", task="flip", episodes=3)
    config = tiny_config("acp", "flip")
    load_dataset(store, config, seed=0)  # all episodes had the default camera: fine
    moved = [0.0, 0.06, 0.04, -0.64, 0.0, 3.1416]
    zarr.open_group(str(store), mode="r+")["episode_0001"].attrs["camera_mount"] = moved
    with pytest.raises(UserError, match="episode_0001 was recorded with camera mount"):
        load_dataset(store, config, seed=0)


def test_training_warns_of_an_episode_that_alone_widens_the_normaliser(capsys):
    config = tiny_config("acp")
    rng = np.random.default_rng(1)
    n, h, d = 60, config.horizon, config.action_dim
    actions = rng.uniform(-0.01, 0.01, size=(n, h, d)).astype(np.float32)
    poses = rng.uniform(-0.01, 0.01, size=(n, 36)).astype(np.float32)
    episode = np.repeat(np.arange(6), 10)
    data = SimpleNamespace(config=config, actions=actions, pose_features=poses,
                           sample_episodes=lambda: episode,
                           episodes=[SimpleNamespace(name=f"episode_{i:04d}") for i in range(6)])
    assert warn_of_stray_episodes(data) == [] and capsys.readouterr().err == ""
    actions[episode == 3, :, 0] += 0.5  # the hand of episode 3 runs half a metre away
    lines = warn_of_stray_episodes(data)
    err = capsys.readouterr().err
    assert lines and all("episode_0003" in line and "action range of column 0" in line
                         for line in lines) and err.splitlines() == lines
    # a least half-width of the position ranges as wide as that run: no episode sets the range
    data.config = tiny_config("acp", action_position_halfspan=0.3)
    assert warn_of_stray_episodes(data) == [] and capsys.readouterr().err == ""

"""The policy's networks: encoder shapes, causality of the force convolution, the CLIP tower's
loading, the action features, the normaliser, and that every parameter is trained."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
import pytest
import torch

from acp_drake.control.rotations import quat_normalize, quat_to_matrix
from acp_drake.errors import UserError
from acp_drake.policy.actions import (
    VIRTUAL_TARGET_ENCODINGS,
    action_position_mask,
    decode_actions,
    encode_actions,
    pose_features,
    pose_to_9d,
    relative_pose,
    stiffness_matrices,
)
from acp_drake.policy.config import ClipConfig, PolicyConfig
from acp_drake.policy.model.clip_vit import ClipVisionTower
from acp_drake.policy.model.conditional_unet1d import ConditionalUnet1D
from acp_drake.policy.model.coordconv import CoordConv2d
from acp_drake.policy.model.force_conv import CausalConvEncoder
from acp_drake.policy.model.force_encoder import ForceEncoder
from acp_drake.policy.model.fusion import TokenFusion
from acp_drake.policy.model.image_encoder import ImageEncoder, crop_images
from acp_drake.policy.model.resnet import ResNet18GN
from acp_drake.policy.model.small_cnn import SmallCNN
from acp_drake.policy.normalizer import Normalizer, widened_ranges
from tests.policy_data import random_obs, tiny_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def random_poses(rng, *shape):
    return np.concatenate([rng.normal(size=shape + (3,)),
                           quat_normalize(rng.normal(size=shape + (4,)))], axis=-1)


def test_image_encoders_shapes():
    resnet = ResNet18GN(3)
    assert resnet(torch.randn(2, 3, 88, 88)).shape == (2, 512)
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in resnet.modules())
    assert sum(isinstance(m, torch.nn.GroupNorm) for m in resnet.modules()) > 10
    assert SmallCNN()(torch.randn(2, 3, 88, 88)).shape == (2, 128)
    config = PolicyConfig()  # the default: 96 px camera, random 88 px crops
    encoder = ImageEncoder(config)
    frames = torch.randint(0, 256, (2, 2, 3, 96, 96), dtype=torch.uint8)
    assert encoder(frames).shape == (2, 2, config.d_model)


def test_random_crop_in_training_only():
    images = torch.arange(2 * 10 * 10, dtype=torch.float32).view(2, 1, 10, 10)
    centre = crop_images(images, (6, 6), random=False)
    assert torch.equal(centre, images[:, :, 2:8, 2:8])
    torch.manual_seed(1)
    crops = [crop_images(images, (6, 6), random=True) for _ in range(20)]
    assert any(not torch.equal(c, centre) for c in crops)
    for c in crops:  # each crop is a contiguous window of its own image
        for b in range(2):
            top, left = divmod(int(c[b, 0, 0, 0]) - 100 * b, 10)
            assert torch.equal(c[b], images[b, :, top:top + 6, left:left + 6])
    encoder = ImageEncoder(tiny_config()).eval()
    frames = torch.randint(0, 256, (1, 2, 3, 32, 32), dtype=torch.uint8)
    assert torch.equal(encoder(frames), encoder(frames))  # evaluation: deterministic


def test_fft_force_encoder_is_resnet18_with_six_channels_and_coordconv():
    config = PolicyConfig()
    encoder = ForceEncoder(config)
    first = encoder.backbone.stem[0]
    assert isinstance(first, CoordConv2d) and first.conv.in_channels == 6 + 2
    blocks = [m for m in encoder.backbone.modules() if type(m).__name__ == "BasicBlock"]
    assert len(blocks) == 8  # ResNet-18: 2-2-2-2
    assert encoder(torch.randn(3, 6, 30, 17)).shape == (3, 1, config.d_model)


def test_fft_conv_sees_the_last_second_and_the_newest_samples_as_two_tokens():
    """fft_conv: the spectrogram of the window and its newest conv_samples, each normalised by
    its own statistics and encoded into a token of its own."""
    from acp_drake.policy.features import force_inputs, model_inputs

    config = tiny_config("acp", force_encoder="fft_conv")
    assert config.for_variant("acp").force_encoder == "fft_conv"
    assert config.for_variant("acp_conv").force_encoder == "conv"
    rng = np.random.default_rng(5)
    window = rng.normal(size=(1, 1000, 6)).astype(np.float32)
    inputs = force_inputs(window, config)
    assert inputs["force"].shape == (1, 6, 30, 17)
    assert np.array_equal(inputs["force_recent"], window[:, -config.conv_samples:])
    older = window.copy()
    older[:, 100] += 10.0  # outside the newest 32: the spectrogram sees it, the recent part not
    changed = force_inputs(older, config)
    assert np.array_equal(changed["force_recent"], inputs["force_recent"])
    assert not np.allclose(changed["force"], inputs["force"])
    with pytest.raises(ValueError, match="fft_conv"):
        force_inputs(inputs["force"], config)  # a spectrogram alone lacks the newest samples
    encoder = ForceEncoder(config)
    tokens = encoder(torch.from_numpy(inputs["force"]), torch.from_numpy(inputs["force_recent"]))
    assert tokens.shape == (1, 2, config.d_model)
    recent = torch.from_numpy(inputs["force_recent"]) + 1.0
    moved = encoder(torch.from_numpy(inputs["force"]), recent)
    assert torch.equal(moved[:, 0], tokens[:, 0]) and not torch.allclose(moved[:, 1], tokens[:, 1])
    obs = random_obs(config, rng)
    forces = np.stack([model_inputs(random_obs(config, rng), config)["force_recent"]
                       for _ in range(20)])
    specs = np.stack([model_inputs(random_obs(config, rng), config)["force"] for _ in range(20)])
    normalizer = Normalizer(config).fit(np.zeros((20, config.horizon, config.action_dim)),
                                        np.zeros((20, 36)), specs, 3.0 * forces + 2.0)
    recent = normalizer.normalize("force_recent", torch.from_numpy(3.0 * forces + 2.0)).numpy()
    assert np.allclose(recent.mean(axis=(0, 2)), 0, atol=1e-4)
    assert np.allclose(recent.std(axis=(0, 2)), 1, atol=1e-3)
    assert model_inputs(obs, config).keys() == {"image", "pose", "force", "force_recent"}
    with pytest.raises(UserError, match="force_swap_prob"):
        tiny_config("acp", force_encoder="fft_conv",
                    train=dc.replace(config.train, force_swap_prob=0.2))


def test_causal_convolution_shapes_and_causality():
    encoder = CausalConvEncoder(6, 64, 768)
    assert len(encoder.layers) == 5 and encoder.receptive_field == 32
    x = torch.randn(2, 32, 6)
    assert encoder(x).shape == (2, 768)
    before = encoder.forward_sequence(x)
    assert before.shape == (2, 768, 32)
    for k in (0, 10, 31):
        y = x.clone()
        y[:, k] += 5.0
        after = encoder.forward_sequence(y)
        assert torch.allclose(after[..., :k], before[..., :k])  # the past ignores the future
        assert not torch.allclose(after[..., k:], before[..., k:])
    # The newest output sees every one of the 32 samples.
    assert not torch.allclose(encoder(torch.cat([x[:, :1] + 1.0, x[:, 1:]], 1)), encoder(x))


def test_clip_vit_loads_a_saved_state_dict(tmp_path):
    tower = ClipVisionTower((32, 32), patch=16, width=64, layers=2, heads=1, output_dim=24)
    path = tmp_path / "clip.pt"
    torch.save({f"visual.{k}": v for k, v in tower.state_dict().items()}
               | {"token_embedding.weight": torch.zeros(3, 3)}, path)
    config = tiny_config(image_encoder="clip_vit", crop_size=[32, 32],
                         encoder_input_size=[32, 32], clip=ClipConfig(weights=str(path)))
    encoder = ImageEncoder(config).eval()
    x = torch.randn(2, 3, 32, 32)
    assert torch.allclose(encoder.backbone(x), tower(x))
    assert (config.clip.width, config.clip.layers, config.clip.output_dim) == (64, 2, 24)
    bigger = ClipVisionTower.from_weights(path, (48, 48))  # positional embedding resampled
    assert bigger.positional_embedding.shape == (3 * 3 + 1, 64)
    assert bigger(torch.randn(1, 3, 48, 48)).shape == (1, 24)
    (tmp_path / "bad.pt").write_text("not weights")
    with pytest.raises(UserError, match="cannot read"):
        ClipVisionTower.from_weights(tmp_path / "bad.pt", (32, 32))
    with pytest.raises(UserError, match="not found"):
        ClipVisionTower.from_weights(tmp_path / "missing.pt", (32, 32))


def test_fusion_and_unet_shapes():
    fusion = TokenFusion(6, 32, 4)
    assert fusion(torch.randn(2, 6, 32)).shape == (2, 6 * 32)
    unet = ConditionalUnet1D(38, 50, [16, 32, 64])
    out = unet(torch.randn(2, 16, 38), torch.tensor([0, 49]), torch.randn(2, 50))
    assert out.shape == (2, 16, 38)


def test_spatial_softmax_finds_where_a_feature_is():
    from acp_drake.policy.model.spatial_softmax import SpatialSoftmax

    pool = SpatialSoftmax(4, keypoints=2)
    with torch.no_grad():  # keypoint 0 follows channel 0, keypoint 1 channel 1, sharply
        pool.keypoints.weight.zero_()
        pool.keypoints.bias.zero_()
        pool.keypoints.weight[0, 0] = pool.keypoints.weight[1, 1] = 50.0
    features = torch.zeros(1, 4, 9, 9)
    features[0, 0, 0, 8] = 1.0  # top right
    features[0, 1, 6, 2] = 1.0  # row 6 (0.5), column 2 (-0.5)
    rows_cols = pool(features).view(2, 2)
    assert torch.allclose(rows_cols, torch.tensor([[-1.0, 1.0], [0.5, -0.5]]), atol=1e-3)
    # The keypoints move with the features.
    moved = torch.roll(features, shifts=(1, -1), dims=(2, 3))
    assert not torch.allclose(pool(moved), pool(features), atol=0.1)


@pytest.mark.parametrize("encoder", ["small_cnn", "resnet18_gn"])
def test_image_encoder_with_spatial_softmax(encoder):
    config = tiny_config("acp", "wipe", image_encoder=encoder, image_pool="spatial_softmax",
                         spatial_keypoints=8)
    image = ImageEncoder(config)
    assert image.pool is not None and image.proj.in_features == 16
    frames = torch.randint(0, 256, (2, 2, 3, 32, 32), dtype=torch.uint8)
    assert image(frames).shape == (2, 2, config.d_model)
    assert ImageEncoder(tiny_config("acp", "wipe", image_encoder=encoder)).pool is None
    if encoder == "small_cnn":  # the last layer keeps its resolution for the keypoints
        assert image.backbone.features(torch.randn(1, 3, 28, 28)).shape[-2:] == (4, 4)
    with pytest.raises(UserError, match="image_pool"):
        tiny_config(image_pool="max")


@pytest.mark.parametrize("variant,encoder", [("acp", "resnet18_gn"), ("acp_conv", "small_cnn"),
                                             ("compliant", "clip_vit"),
                                             ("acp", "small_cnn_spatial_softmax"),
                                             ("acp", "small_cnn_fft_conv")])
def test_every_parameter_gets_a_gradient(variant, encoder):
    from acp_drake.policy.acp_policy import ACPPolicy

    extra = {}
    if encoder == "small_cnn_spatial_softmax":
        encoder, extra = "small_cnn", {"image_pool": "spatial_softmax", "spatial_keypoints": 4}
    if encoder == "small_cnn_fft_conv":
        encoder, extra = "small_cnn", {"force_encoder": "fft_conv"}
    if encoder == "clip_vit":
        extra = {"crop_size": [32, 32], "encoder_input_size": [32, 32],
                 "clip": ClipConfig(width=64, layers=1, heads=2, output_dim=16)}
    config = tiny_config(variant, "wipe", image_encoder=encoder, **extra)
    policy = ACPPolicy(config)
    rng = np.random.default_rng(0)
    from acp_drake.policy.features import model_inputs

    items = [model_inputs(random_obs(config, rng), config) for _ in range(3)]
    batch = {k: torch.from_numpy(np.stack([i[k] for i in items])) for k in items[0]}
    batch["action"] = torch.randn(3, config.horizon, config.action_dim)
    policy.compute_loss(batch).backward()
    names = [n for n, p in policy.named_parameters() if p.grad is None or not
             torch.any(p.grad != 0) or not torch.all(torch.isfinite(p.grad))]
    assert names == []
    assert any(n.startswith("obs_encoder.forces.") for n, _ in policy.named_parameters())
    assert any(n.startswith("obs_encoder.fusion.") for n, _ in policy.named_parameters())


def test_action_features_round_trip_and_frames():
    rng = np.random.default_rng(1)
    observed, ref, virt = random_poses(rng), random_poses(rng, 16), random_poses(rng, 16)
    k = rng.uniform(200, 5000, 16)
    for encoding in VIRTUAL_TARGET_ENCODINGS:
        action = encode_actions(ref, observed, virt, k, encoding=encoding)
        assert action.shape == (16, 19)
        out = decode_actions(action, observed, encoding=encoding)
        for key, want in (("reference_pose", ref), ("virtual_target", virt)):
            got = out[key]
            assert np.allclose(got[:, :3], want[:, :3])
            assert np.allclose(np.abs(np.sum(got[:, 3:] * want[:, 3:], -1)), 1.0)
        assert np.allclose(out["stiffness"], k)
    with pytest.raises(ValueError, match="encoding"):
        encode_actions(ref, observed, virt, k, encoding="world")
    # The 6-D rotation is the first two COLUMNS of R.
    R = quat_to_matrix(observed[3:])
    assert np.allclose(pose_to_9d(observed)[3:], np.r_[R[:, 0], R[:, 1]])
    # Relative to the observed pose: the observed pose is the identity.
    assert np.allclose(pose_to_9d(relative_pose(observed, observed)),
                       [0, 0, 0, 1, 0, 0, 0, 1, 0], atol=1e-12)
    features = pose_features(random_poses(rng, 3))
    assert features.shape == (36,) and np.allclose(features[18:27], [0, 0, 0, 1, 0, 0, 0, 1, 0])


def test_baselines_produce_their_uniform_stiffness():
    rng = np.random.default_rng(2)
    observed, ref = random_poses(rng), random_poses(rng, 16)
    for variant, k in (("stiff", 5000.0), ("compliant", 500.0)):
        config = PolicyConfig().for_variant(variant)
        assert config.action_dim_per_arm == 9 and set(config.decoder_k_highs) == {k}
        out = decode_actions(encode_actions(ref, observed), observed, config.uniform_stiffness)
        assert np.allclose(out["virtual_target"], out["reference_pose"])
        K = stiffness_matrices(out, k_high=config.decoder_k_highs[0])
        assert np.allclose(K, k * np.eye(3))
    acp = PolicyConfig()
    assert acp.action_dim == 38 and acp.for_task("flip").action_dim == 19
    virt = ref.copy()
    virt[:, 2] -= 0.01  # pressing 1 cm down with k = 300 N/m
    K = stiffness_matrices({"reference_pose": ref, "virtual_target": virt,
                            "stiffness": np.full(16, 300.0)}, acp.decoder_k_highs[0])
    assert np.allclose(K[:, 2, 2], 300.0) and np.allclose(K[:, 0, 0], 5000.0)


def test_normalizer_maps_to_unit_range_and_leaves_rotations():
    config = tiny_config("acp_conv")
    rng = np.random.default_rng(3)
    action = rng.normal(size=(50, config.horizon, config.action_dim)) * 3 + 1
    pose = rng.normal(size=(50, 36))
    force = rng.normal(size=(50, 1, config.conv_samples, 6)) * 4 + 2
    normalizer = Normalizer(config).fit(action, pose, force)
    a = normalizer.normalize("action", torch.tensor(action, dtype=torch.float32)).numpy()
    position = np.r_[0:3, 9:12, 18]
    assert np.allclose(a[..., position].min(axis=(0, 1)), -1, atol=1e-5)
    assert np.allclose(a[..., position].max(axis=(0, 1)), 1, atol=1e-5)
    assert np.allclose(a[..., 3:9], action[..., 3:9], atol=1e-5)
    back = normalizer.unnormalize("action", torch.tensor(a)).numpy()
    assert np.allclose(back, action, atol=1e-4)
    f = normalizer.normalize("force", torch.tensor(force, dtype=torch.float32)).numpy()
    assert np.allclose(f.mean(axis=(0, 2)), 0, atol=1e-4)
    assert np.allclose(f.std(axis=(0, 2)), 1, atol=1e-3)
    flat = Normalizer(config).fit(np.ones_like(action), pose)  # constant: centred, not blown up
    assert torch.allclose(flat.action_scale, torch.ones_like(flat.action_scale))


def test_action_position_halfspan_widens_only_narrow_position_columns():
    """With a least half-width the actions' position columns (reference, and the virtual
    target encoded "observed") map at least +-halfspan around their mid-range to [-1, 1], so
    DDIM's clip to [-1, 1] still allows motion beyond the demonstrations'; wider columns, k and
    the rotations are as plain min-max leaves them."""
    config = dc.replace(tiny_config("acp", "flip"), action_position_halfspan=0.1)
    rng = np.random.default_rng(4)
    action = rng.uniform(-0.005, 0.005, size=(40, config.horizon, config.action_dim))
    action[..., 0] = rng.uniform(0.2, 0.6, size=action.shape[:2])  # x spans 40 cm
    action[..., 18] = rng.uniform(200.0, 5000.0, size=action.shape[:2])  # k
    pose = rng.normal(size=(40, 36))
    plain = Normalizer(tiny_config("acp", "flip")).fit(action, pose)
    wide = Normalizer(config).fit(action, pose)
    a = wide.normalize("action", torch.tensor(action, dtype=torch.float32)).numpy()
    narrow = [1, 2, 9, 10, 11]
    mid = 0.5 * (action.min(axis=(0, 1)) + action.max(axis=(0, 1)))
    assert np.allclose(wide.action_scale[narrow].numpy(), 1.0 / 0.1)  # +-0.1 m -> +-1
    edge = torch.tensor(mid[narrow] + 0.1, dtype=torch.float32)
    assert np.allclose((edge * wide.action_scale[narrow] + wide.action_offset[narrow]).numpy(),
                       1.0, atol=1e-4)
    assert np.abs(a[..., narrow]).max() < 0.06  # the +-5 mm of the demonstrations
    same = [0, 18] + list(range(3, 9)) + list(range(12, 18))
    assert torch.allclose(wide.action_scale[same], plain.action_scale[same])
    assert torch.allclose(wide.action_offset[same], plain.action_offset[same])
    assert torch.equal(wide.pose_scale, plain.pose_scale)
    offset = dc.replace(config, virtual_target_encoding="offset")  # an offset spans mm
    assert action_position_mask(1, 19, "offset").tolist() == [True] * 3 + [False] * 16
    assert np.flatnonzero(action_position_mask(2, 9)).tolist() == [0, 1, 2, 9, 10, 11]
    assert torch.equal(Normalizer(offset).fit(action, pose).action_scale[9:12],
                       plain.action_scale[9:12])
    with pytest.raises(UserError, match="action_position_halfspan"):
        dc.replace(config, action_position_halfspan=-0.1).validate()


def test_one_episode_that_alone_widens_a_range_is_found():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(6), 40)
    values = rng.uniform(-0.01, 0.01, size=(240, 3))  # six episodes within 2 cm
    identity = np.array([False, False, True])
    assert widened_ranges(values, groups, identity) == []
    values[groups == 4, 1] += np.linspace(0.0, 0.1, 40)  # episode 4 sweeps 10 cm
    values[groups == 2, 2] += 5.0  # an identity column (a rotation entry) is not checked
    found = widened_ranges(values, groups, identity)
    assert [(g, col) for g, col, _ in found] == [(4, 1)] and found[0][2] > 4.0
    values[groups == 5, 0] -= 0.005  # a quarter further than the others: within the factor
    assert [(g, col) for g, col, _ in widened_ranges(values, groups, identity)] == [(4, 1)]
    # a least width as wide as the sweep leaves the others their share of [-1, 1]
    assert widened_ranges(values, groups, identity, min_span=np.array([0.0, 0.2, 0.0])) == []


def test_config_presets_and_validation():
    paper = PolicyConfig.paper("wipe")
    assert (paper.image_encoder, paper.unet.down_dims, paper.num_inference_steps,
            paper.train.batch_size, paper.horizon) == ("clip_vit", [256, 512, 1024], 16, 128, 32)
    assert PolicyConfig().for_variant("acp_conv").force_encoder == "conv"
    with pytest.raises(UserError, match="variant"):
        PolicyConfig().for_variant("soft")
    with pytest.raises(UserError, match="execute_steps"):
        dc.replace(PolicyConfig(), execute_steps=17).validate()
    with pytest.raises(UserError, match="image_stride"):
        dc.replace(PolicyConfig(), image_stride=0).validate()


def test_frame_token_cache_changes_nothing_but_the_cost():
    from acp_drake.policy.acp_policy import ACPPolicy
    from acp_drake.policy.features import model_inputs

    config = tiny_config("acp", "wipe")
    policy = ACPPolicy(config).eval()
    rng = np.random.default_rng(4)
    obs = random_obs(config, rng)
    batch = {k: torch.from_numpy(v)[None] for k, v in model_inputs(obs, config).items()}
    want = policy.sample(batch, generator=torch.Generator().manual_seed(0))  # no cache
    policy.observe({"images": obs["images"][:, :1]})  # the older frames arrive first
    assert len(policy._frame_tokens) == 2
    got = policy.predict_action(obs, generator=torch.Generator().manual_seed(0))
    assert len(policy._frame_tokens) == 4
    decoded = decode_actions(want[0, :, :19].double().numpy(), obs["poses"][0, -1],
                             encoding=config.virtual_target_encoding)
    assert np.allclose(got["reference_pose"][0], decoded["reference_pose"], atol=1e-6)
    with torch.no_grad():  # new weights: the cached tokens are dropped
        next(policy.parameters()).add_(1.0)
    policy.predict_action(obs)
    assert len(policy._frame_tokens) == 4
    assert policy._frame_tokens_version == sum(p._version for p in policy.parameters())


def test_reseeded_sampling_repeats_and_another_seed_differs():
    from acp_drake.policy.acp_policy import ACPPolicy

    config = tiny_config("acp", "flip")
    policy = ACPPolicy(config).eval()
    obs = random_obs(config, np.random.default_rng(5))
    plans = []
    for seed in (3, 3, 4):
        policy.reseed(seed)
        plans.append([policy.predict_action(obs)["reference_pose"] for _ in range(2)])
    assert np.array_equal(plans[0][0], plans[1][0]) and np.array_equal(plans[0][1], plans[1][1])
    assert not np.array_equal(plans[0][0], plans[0][1])  # the noise moves on between plans
    assert not np.array_equal(plans[0][0], plans[2][0])
    policy.config = dc.replace(config, sampling_seed_offset=1)  # seed 3 now samples as 4 did
    policy.reseed(3)
    assert np.array_equal(policy.predict_action(obs)["reference_pose"], plans[2][0])


def test_sampled_plans_are_chosen_by_coherence_or_consensus():
    from acp_drake.policy.acp_policy import ACPPolicy
    from acp_drake.policy.features import model_inputs
    from acp_drake.policy.plan_selection import plan_positions

    config = dc.replace(tiny_config("acp", "flip"), plan_samples=4)
    policy = ACPPolicy(config).eval()
    obs = random_obs(config, np.random.default_rng(6))
    batch = {k: torch.from_numpy(v)[None] for k, v in model_inputs(obs, config).items()}
    actions = policy.sample(batch, generator=torch.Generator().manual_seed(0),
                            samples_per_observation=4)
    assert actions.shape == (4, config.horizon, config.action_dim)
    candidates = [policy._decode(a.double().numpy(), obs["poses"]) for a in actions]
    assert not np.allclose(candidates[0]["reference_pose"], candidates[1]["reference_pose"])
    for candidate in candidates:  # each is chosen when it continues the old plan
        previous = {key: candidate[key][:, :8] for key in ("reference_pose", "virtual_target")}
        got = policy.predict_action({**obs, "previous_plan": previous},
                                    generator=torch.Generator().manual_seed(0))
        assert np.allclose(got["reference_pose"], candidate["reference_pose"], atol=1e-6)
        assert np.allclose(got["stiffness"], candidate["stiffness"], rtol=1e-5)
    points = np.stack([plan_positions(c["reference_pose"], c["virtual_target"])
                       for c in candidates])
    gaps = np.linalg.norm(points[:, None] - points[None], axis=-1).mean(axis=(2, 3, 4))
    medoid = int(np.argmin(gaps.sum(axis=1)))
    for selection in ("coherent", "consensus"):  # no old plan: the medoid either way
        policy.config = dc.replace(config, plan_selection=selection)
        got = policy.predict_action(obs, generator=torch.Generator().manual_seed(0))
        assert np.allclose(got["reference_pose"], candidates[medoid]["reference_pose"],
                           atol=1e-6)
    with pytest.raises(UserError, match="plan_samples"):
        dc.replace(config, plan_samples=0).validate()
    with pytest.raises(UserError, match="plan_selection"):
        dc.replace(config, plan_selection="best").validate()


def test_virtual_target_encodings_hold_the_offset_and_the_force():
    # A virtual target 4 mm along the reference's tool z, at k = 800 N/m: "offset" holds the
    # offset in the reference frame, "force" the spring force k d = 3.2 N, whatever the
    # observed pose; "observed" mixes in where the reference is from the observed pose.
    rng = np.random.default_rng(5)
    observed, ref = random_poses(rng), random_poses(rng, 4)
    R = quat_to_matrix(ref[:, 3:])
    virt = ref.copy()
    virt[:, :3] += 0.004 * R[:, :, 2]
    k = np.full(4, 800.0)
    offset = encode_actions(ref, observed, virt, k, encoding="offset")
    force = encode_actions(ref, observed, virt, k, encoding="force")
    assert np.allclose(offset[:, 9:12], [0, 0, 0.004]) and np.allclose(force[:, 9:12], [0, 0, 3.2])
    assert np.allclose(offset[:, 12:18], [1, 0, 0, 0, 1, 0])  # same orientation as the ref
    observed_enc = encode_actions(ref, observed, virt, k, encoding="observed")
    assert not np.allclose(observed_enc[:, 9:12], offset[:, 9:12], atol=1e-3)
    # Decoding "force" with half the stiffness doubles the offset: the force is kept.
    force[:, 18] = 400.0
    out = decode_actions(force, observed, encoding="force")
    d = out["virtual_target"][:, :3] - out["reference_pose"][:, :3]
    assert np.allclose(np.linalg.norm(d, axis=-1), 0.008)
    assert np.allclose(out["stiffness"] * np.linalg.norm(d, axis=-1), 3.2)
    # Checkpoints written before the field was added decode as "observed".
    from acp_drake.policy.config import config_from_dict
    old = dc.asdict(dc.replace(PolicyConfig(), virtual_target_encoding="force"))
    del old["virtual_target_encoding"]
    assert config_from_dict(old).virtual_target_encoding == "observed"
    assert PolicyConfig().virtual_target_encoding == "observed"
    with pytest.raises(UserError, match="virtual_target_encoding"):
        dc.replace(PolicyConfig(), virtual_target_encoding="world").validate()

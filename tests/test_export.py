"""`python -m acp_drake.export`: a final checkpoint reduced to float16 inference weights."""

from __future__ import annotations

import pytest
import torch

from acp_drake.export import main
from acp_drake.policy.acp_policy import ACPPolicy
from acp_drake.policy.checkpoint import load_checkpoint, load_policy, save_checkpoint
from tests.policy_data import tiny_config


def test_export_keeps_the_inference_weights_in_half_precision(tmp_path):
    source, exported = tmp_path / "policy.pt", tmp_path / "shipped.pt"
    policy = ACPPolicy(tiny_config("acp", "flip")).eval()
    save_checkpoint(source, policy, final=True, epoch=3)
    main([str(source), str(exported)])
    record = load_checkpoint(exported)
    assert record["raw_model"] is None and record["epoch"] == 3
    assert record["machine"] == load_checkpoint(source)["machine"]  # where it was trained
    assert all(v.dtype != torch.float32 for v in record["model"].values())
    assert exported.stat().st_size < source.stat().st_size
    loaded = load_policy(exported)  # strict: every tensor is there
    for (name, want), got in zip(policy.state_dict().items(), loaded.state_dict().values(),
                                 strict=True):
        assert got.dtype == want.dtype, name  # loading casts back to float32
        assert torch.allclose(got, want, rtol=1e-3, atol=1e-4), name


def test_a_resumable_checkpoint_is_a_one_line_error(tmp_path, capsys):
    source = tmp_path / "latest.pt"
    save_checkpoint(source, ACPPolicy(tiny_config("acp", "flip")), final=False)
    with pytest.raises(SystemExit) as exit_info:
        main([str(source), str(tmp_path / "out.pt")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "not a final checkpoint" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out.pt").exists()


def test_a_stiff_run_ships_as_the_compliant_baseline(tmp_path):
    source, exported = tmp_path / "policy.pt", tmp_path / "compliant.pt"
    policy = ACPPolicy(tiny_config("stiff", "flip")).eval()
    save_checkpoint(source, policy, final=True)
    main([str(source), str(exported), "--as-variant", "compliant"])
    record = load_checkpoint(exported)
    assert record["trained_as"] == "stiff" and record["config"]["variant"] == "compliant"
    loaded = load_policy(exported)
    assert loaded.config.variant == "compliant" and loaded.config.uniform_stiffness == 500.0
    for name, want in policy.state_dict().items():
        assert torch.allclose(loaded.state_dict()[name], want, rtol=1e-3, atol=1e-4), name


def test_only_a_baseline_ships_as_another_variant(tmp_path, capsys):
    source = tmp_path / "policy.pt"
    save_checkpoint(source, ACPPolicy(tiny_config("acp", "flip")), final=True)
    with pytest.raises(SystemExit) as exit_info:
        main([str(source), str(tmp_path / "out.pt"), "--as-variant", "compliant"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "cannot be shipped as compliant" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out.pt").exists()


def test_execution_settings_are_written_into_the_exported_config(tmp_path):
    source, exported = tmp_path / "policy.pt", tmp_path / "force.pt"
    save_checkpoint(source, ACPPolicy(tiny_config("acp", "flip")), final=True)
    main([str(source), str(exported), "--execution_text",
          "{waypoint_interpolation: force, crossfade_steps: 2, plan_samples: 4, "
          "plan_selection: consensus}"])
    loaded = load_policy(exported)
    assert loaded.config.waypoint_interpolation == "force"
    assert loaded.config.crossfade_steps == 2
    assert (loaded.config.plan_samples, loaded.config.plan_selection) == (4, "consensus")
    assert load_policy(source).config.waypoint_interpolation == "pose"  # the source unchanged


def test_an_arms_k_high_is_an_execution_setting(tmp_path):
    source, exported = tmp_path / "policy.pt", tmp_path / "soft.pt"
    save_checkpoint(source, ACPPolicy(tiny_config("acp", "flip")), final=True)
    main([str(source), str(exported), "--execution_text", "{arm_k_high: [1200]}"])
    assert load_policy(exported).config.decoder_k_highs == [1200.0]
    assert load_policy(source).config.decoder_k_highs == [5000.0]


@pytest.mark.parametrize("text,message", [
    ("{horizon: 8}", "horizon cannot be changed after training"),
    ("{crossfade_steps: 99}", "crossfade_steps must be in"),
    ("{waypoint_interpolation: cubic}", "waypoint_interpolation must be"),
    ("{plan_samples: 0}", "plan_samples must be >= 1"),
    ("{arm_k_high: [1000, 2000]}", "arm_k_high needs one positive stiffness per arm"),
    ("{arm_k_high: [-1000]}", "arm_k_high needs one positive stiffness per arm"),
    ("[1", "is not YAML"),
    ("3", "must be a mapping"),
])
def test_bad_execution_settings_are_one_line_errors(tmp_path, capsys, text, message):
    source = tmp_path / "policy.pt"
    save_checkpoint(source, ACPPolicy(tiny_config("acp", "flip")), final=True)
    with pytest.raises(SystemExit) as exit_info:
        main([str(source), str(tmp_path / "out.pt"), "--execution_text", text])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out.pt").exists()

# PolicyConfig overrides of the shipped vase-wiping policies (all four variants), the same as
# the flipping policies' but for 15 epochs, the image history, the training seed, the
# contact-height loss and the execution settings below, and the paper's spectrogram (the
# flipping ones keep the sign of its 0 Hz bin): on 200 two-arm demonstrations ACP trained
# alone on a 2-core CPU in 16 min (157 samples/s), acp_conv and stiff at once in 27 min
# (92-95 samples/s each):
#   python -m acp_drake.train --task wipe --data data/wipe.zarr --variant V \
#       --config policies/wipe/train.yaml --out runs/wipe_V
# (stiff and compliant are one network: `python -m acp_drake.export runs/wipe_stiff/policy.pt
# policies/wipe/compliant.pt --as-variant compliant`).
# A four-layer CNN on the 88 px crop resized to 64 px instead of a ResNet-18, narrower
# ResNet stages in the FFT force encoder and 128-wide tokens: about 9x the training
# throughput of the defaults. The U-Net predicts the clean actions ("sample"), which a small
# budget learns far sooner than the noise.
image_encoder: small_cnn
encoder_input_size: [64, 64]
resnet_widths: [16, 32, 64, 128]
d_model: 128
prediction_type: sample
# Executed with the spring force and k interpolated between waypoints, and each new plan
# cross-faded from the last over 3 waypoints (README "In the diagram"): the authors' execution
# (poses interpolated, k held, plans switched at once) commanded force spikes of several times
# both waypoints' forces wherever k rose.
waypoint_interpolation: force
crossfade_steps: 3
# Eight plans drawn per re-plan and the one that continues the replaced plan executed
# (Bidirectional Decoding's backward coherence; README "In the diagram"): chosen on the
# validation seeds, 21 of 40 and 20 of 40 fresh ones against 15 and 12 with one plan.
plan_samples: 8
plan_selection: coherent
train:
  epochs: 15  # 4350 steps; ACP's validation loss is flat from epoch 10
  batch_size: 32
  warmup_steps: 200
  checkpoint_every: 5
  # The shipped wiping policies' training seed (their episode split and initial weights):
  # seeds 0, 1 and 2 of this recipe scored 28, 32 and 20 of the 40 validation trials
  # (README "Vase wiping").
  seed: 1
# Three frames 0.5 s apart (t, t - 0.5 and t - 1.0 s): the wiping camera still shows the
# mark as it was before the sponge came over it.
n_obs_images: 3
image_stride: 5
# An auxiliary training loss regresses, from the wiping camera's newest frame token, how far
# the wiping arm's first contact lies above it, on the samples before that contact
# (acp_drake.policy.contact_height): the encoder must read where the mark is while the hand
# is still away from the vase. Training only; deployed, the policy is unchanged.
contact_height_weight: 0.03

# PolicyConfig overrides of the shipped vase-wiping policies (all four variants), the same as
# the flipping policies': on 151 two-arm demonstrations, three variants training at once on a
# 2-core CPU took 47 min (about 72 samples/s each):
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
train:
  epochs: 20
  batch_size: 32
  warmup_steps: 200
  checkpoint_every: 5

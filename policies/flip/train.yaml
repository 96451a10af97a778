# PolicyConfig overrides of the shipped item-flipping policies (all four variants), sized so
# that each trains on one core of a 2-core CPU in under an hour: on 230 demonstrations, two
# variants training at once beside an evaluation took 45 min (91-92 samples/s each):
#   python -m acp_drake.train --task flip --data data/flip_hold.zarr --variant V \
#       --config policies/flip/train.yaml --out runs/flip_V
# (stiff and compliant are one network: `python -m acp_drake.export runs/flip_stiff/policy.pt
# policies/flip/compliant.pt --as-variant compliant`).
# A four-layer CNN on the 88 px crop resized to 64 px instead of a ResNet-18, narrower
# ResNet stages in the FFT force encoder and 128-wide tokens: about 9x the training
# throughput of the defaults. The U-Net predicts the clean actions ("sample"), which a small
# budget learns far sooner than the noise. The spectrogram's 0 Hz bin keeps the force's sign
# (signed_dc), so that a push and a pull read differently: see README "Item flipping".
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
spectrogram:
  signed_dc: true

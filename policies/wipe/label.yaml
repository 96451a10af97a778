# LabelConfig overrides of the store behind the shipped vase-wiping policies:
#   python -m acp_drake.label data/wipe.zarr --config policies/wipe/label.yaml
# The paper's rule with its ramp ending at 2 N instead of 5 N, as for flipping. The simulated
# teacher wipes with a median 1 s average contact force of about 3 N, so with f_max = 5 N most
# wiping samples sat on the ramp (median k 2200 N/m) with the virtual target within 3 mm of the
# pose, where a millimetre of predicted target is two newtons of press. With f_max = 2 N the
# median wiping sample sits at k_min (200 N/m) with its virtual target 15 mm ahead.
# See README "Vase wiping".
f_max: 2.0

# LabelConfig overrides of the store behind the shipped item-flipping policies:
#   python -m acp_drake.label data/flip_hold.zarr --config policies/flip/label.yaml
# The paper's rule with its ramp ending at 2 N instead of 5 N. The simulated teacher pushes
# thin items with 2-6 N (its pivot force is capped at 300 N/m times the item's thickness), so
# with f_max = 5 N most of its pushes sat on the ramp at k > 2000 N/m with the virtual target
# within 2 mm of the pose, where a millimetre of predicted target is a newton of push. With
# f_max = 2 N they sit at k_min (200 N/m) with the virtual target a centimetre or more ahead.
# See README "Item flipping".
f_max: 2.0

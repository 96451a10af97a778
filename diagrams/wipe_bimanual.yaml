# Two UR5e arms with sponge tools on either side of the table, facing each other (the
# vase-wiping station): with --policy teacher the right arm wipes the vase and the left arm
# holds it; with the scripted demo the right arm presses and slides on the table and the left
# arm holds still. Run with --scenario_file.
# Every field is a field of acp_drake.config.Scenario; omitted fields keep their defaults.
task: wipe
random_seed: 0
simulation_duration: 14.0                # at most: a teacher episode ends 1 s after its last wipe
plant_config:
  time_step: 0.001                     # 1 kHz plant: the wrist sensor samples every step
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: lagged
directives:
- add_model:
    name: table
    file: package://acp_drake/scene/table.sdf
- add_weld:
    parent: world
    child: table::table_top
    X_PC:
      translation: [0.5, 0.0, 0.0]      # table top at z = 0, in front of the robot
arms:
- name: right                          # the wiping arm (arm 0), beside the table, facing +y
  base_pose:
    translation: [0.52, -0.72, 0.0]
    rotation: !Rpy { deg: [0.0, 0.0, 90.0] }
  home_q: [3.1416, -1.3, 1.9, -0.6, 1.5708, 0.0]   # elbow up, tool pointing forward
  tool: sponge
  admittance:                          # evaluation parameters, two arms
    mass: 0.1
    damping: 20.0
    spring_force_clamp: 50.0
    force_limit: 60.0
- name: left                           # the holding arm (arm 1), facing -y
  base_pose:
    translation: [0.52, 0.72, 0.0]
    rotation: !Rpy { deg: [0.0, 0.0, -90.0] }
  home_q: [3.1416, -1.3, 1.9, -0.6, 1.5708, 0.0]
  tool: sponge
  admittance:
    mass: 0.2
    damping: 20.0
    spring_force_clamp: 50.0
    force_limit: 60.0
script:
  start: [0.52, -0.35, 0.0]
  slide: [0.12, 0.0, 0.0]
  approach_height: 0.08
  press_force: 8.0
  k_press: 500.0

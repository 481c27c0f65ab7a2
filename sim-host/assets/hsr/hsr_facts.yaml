# Toyota HSR (hsrb4s) facts for a kinematic/rigid-body RL simulator.
# Units: metres, radians, seconds, kg, N, N*m. Frames follow the URDF (z up, x forward).
# Every number carries a `src` key pointing into `sources` below (repo: path @ commit).
# Derived numbers (computed here from the sourced ones) are marked `derived: true`.

sources:
  URDF: "hsr-project/hsrb_description: robots/hsrb4s.urdf @ 90d003ff2a9dce6b1c6eda374da93e151ec463cb (2023-12-18); copy beside this file (sim-host/assets/hsr/hsrb4s.urdf)"
  XACRO_TOP: "hsr-project/hsrb_description: robots/hsrb4s.urdf.xacro @ 90d003ff2a9dce6b1c6eda374da93e151ec463cb"
  CTRL_HSRB: "hsr-project/hsrb_robot: hsrb_bringup/config/controllers_hsrb.yaml @ 39965ce3877f931e97aa09e29afc6b7fe82728a6"
  CTRL: "hsr-project/hsrb_robot: hsrb_bringup/config/controllers.yaml @ 0afbdd46cf4bbbae51e2d66d11b971e57d234b5b"
  JLIM: "hsr-project/hsrb_manipulation: hsrb_manipulation_launch/config/hsrb_joint_limits.yaml @ d1959de2d16f7f780b1b455e5eb1714fc4dd00c6"
  TWIN: "hsr-project/hsrb_controllers: hsrb_base_controllers/include/hsrb_base_controllers/twin_caster_drive.hpp @ 07d8e43befed86e659ac82e0e67752b63074e4ea"
  GRIPDIST: "hsr-project/hsrb_controllers: hsrb_gripper_controller/src/hrh_gripper_distance.cpp @ d64a5c7052891355600c0f6a2d4fd7a8957f9eef"
  NAV: "hsr-project/hsrb_rosnav: hsrb_rosnav_config/config/move_base.yaml @ bef98b468e940f437f80efcfa958bd354a4ca090"
  COSTMAP: "hsr-project/hsrb_rosnav: hsrb_rosnav_config/config/costmap_common.yaml @ bfd579e978c8b25c70ad32d9a5c789f7c19af606"
  ROBOMECH: "Yamamoto et al., 'Development of Human Support Robot as the research platform of a domestic mobile manipulator', ROBOMECH Journal 2019 (design target: max velocity 0.8 km/h, payload 1.2 kg)"
  # Public IsaacLab HSR extension by mikegroom765 (matches the paper: 87x58 depth, scandots, moving cylinder; very likely the first author's):
  ILAB_CFG: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/assets/hsrb.py @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f (2025-08-25)"
  ILAB_ACT: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/actions/hsr_actions.py @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f"
  ILAB_ENV: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/tasks/manager_based/isaaclab_hsr/isaaclab_hsr_env_cfg.py @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f"
  ILAB_USD: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/hsrb/hsrb4s/hsrb4s.usd (+ configuration/*.usd) @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f, read with usd-core; mesh AABBs/capsule fits in isaaclab_hsr_usd_collision.json beside this file"
  ILAB_CUBE: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/hsrb/blue_cube.usd @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f"
  ILAB_CYL: "mikegroom765/isaaclab_hsr: source/isaaclab_hsr/isaaclab_hsr/hsrb/cylinder.usd @ a01c9330c57c6a3172bb1d69f4248fa6e7de078f"

# ---------------------------------------------------------------- base
base:
  kinematic_model: >
    Omnidirectional "dual-wheel caster drive": two driven wheels on a steerable caster cart
    (base_roll_joint = steer, continuous about z). Inverse kinematics (body twist -> wheel/steer rates)
    in TWIN (Jacobian with r, s=caster offset, w=tread) and re-implemented in ILAB_ACT
    (HSRBaseVelocityControl.inverse_dynamics). For an RL sim it is reasonable to integrate the
    commanded body twist (vx, vy, wz) directly with acceleration/velocity limits.
  tread: {value: 0.266, src: JLIM}
  caster_offset: {value: 0.11, src: JLIM}
  wheel_radius: {value: 0.04, src: JLIM}
  drive_wheels: {origin_in_base_roll_link: [[-0.11, -0.133, 0.04], [-0.11, 0.133, 0.04]], radius: 0.04, width: 0.03, src: URDF}
  passive_casters: {origin_in_base_roll_link: [[0.1495, -0.055, 0.03], [0.1495, 0.055, 0.03]], sphere_radius: 0.03, src: URDF}
  footprint:
    body_collision_radius: {value: 0.2186, note: "max xy radius of base collision mesh (convexDecomposition of base.stl), z 0.012..0.705", src: ILAB_USD}
    bumper_radius: {value: 0.228, note: "front/back bumper mesh ring, z 0.0215..0.037", src: ILAB_USD}
    nav_robot_radius_inflated: {value: 0.30, inflation_radius: 0.10, src: COSTMAP}
    recommended_sim_cylinder: {radius: 0.22, z_min: 0.0, z_max: 0.705, derived: true}
  velocity_limits:
    authors_isaaclab_cmd_scale: {vx: 0.5, vy: 0.5, wz: 0.5, note: "actions in [-1,1] scaled by these (m/s, m/s, rad/s)", src: ILAB_ACT}
    authors_isaaclab_joint_vel_limit: {wheel: 8.0, steer: 8.0, note: "rad/s; twist scaled down uniformly if exceeded", src: ILAB_ACT}
    robot_controller: {yaw_velocity_limit: 1.8, wheel_velocity_limit: 8.5, note: "rad/s; 8.5 rad/s * 0.04 m = 0.34 m/s wheel rim speed", src: CTRL_HSRB}
    robot_controller_accel: {wheel: 41.7, steer: 5.0, note: "rad/s^2 acceleration limits", src: CTRL_HSRB}
    planner_limits: {wheel: {velocity: 8.5, acceleration: 5.0}, caster: {velocity: 1.8, acceleration: 1.8}, src: JLIM}
    nav_stack: {max_vel_x: 0.3, max_vel_y: 0.3, max_vel_theta: 1.5, acc_lim_x: 3.0, acc_lim_y: 3.0, acc_lim_theta: 15.0, src: NAV}
    design_max_speed: {value: 0.222, note: "0.8 km/h", src: ROBOMECH}
  range_sensor: {link: base_range_sensor_link, origin_in_base_link: [0.1675, 0.0, 0.1844], samples: 721, angle: [-2.1, 2.1], range: [0.05, 60.0], rate_hz: 30, src: URDF}
  mass_note: {base_link_mass_in_urdf: 50.0, real_base_link_mass: 11.017971, note: "URDF uses a dummy 50 kg to stabilise gazebo", src: URDF}

# ---------------------------------------------------------------- joints
# origin = parent->child transform (xyz, rpy) from the URDF; limits: position [lo, hi], velocity, effort.
joints:
  torso_lift_joint: {type: prismatic, parent: base_link, child: torso_lift_link, xyz: [0, 0, 0.752], rpy: [0, 0, 0], axis: [0, 0, 1],
                     limit: {lower: 0.0, upper: 0.345, velocity: 0.1, effort: 300.0}, mimic: {joint: arm_lift_joint, multiplier: 0.5}, src: URDF}
  arm_lift_joint:   {type: prismatic, parent: base_link, child: arm_lift_link, xyz: [0, 0, 0.340], rpy: [0, 0, 0], axis: [0, 0, 1],
                     limit: {lower: 0.0, upper: 0.69, velocity: 0.2, effort: 300.0}, src: URDF}
  arm_flex_joint:   {type: revolute, parent: arm_lift_link, child: arm_flex_link, xyz: [0.141, 0.078, 0.0], rpy: [0, 0, 0], axis: [0, -1, 0],
                     limit: {lower: -2.62, upper: 0.0, velocity: 1.2, effort: 100.0}, src: URDF}
  arm_roll_joint:   {type: revolute, parent: arm_flex_link, child: arm_roll_link, xyz: [0.005, 0.0, 0.345], rpy: [0, 0, 0], axis: [0, 0, 1],
                     limit: {lower: -2.09, upper: 3.84, velocity: 2.0, effort: 100.0}, src: URDF}
  wrist_flex_joint: {type: revolute, parent: arm_roll_link, child: wrist_flex_link, xyz: [0, 0, 0], rpy: [0, 0, 0], axis: [0, -1, 0],
                     limit: {lower: -1.92, upper: 1.22, velocity: 1.5, effort: 100.0}, src: URDF}
  wrist_roll_joint: {type: revolute, parent: wrist_flex_link, child: wrist_ft_sensor_mount_link, xyz: [0, 0, 0], rpy: [0, 0, 0], axis: [0, 0, 1],
                     limit: {lower: -1.92, upper: 3.67, velocity: 1.5, effort: 100.0}, src: URDF}
  wrist_ft_chain: {note: "mount -(0,0,0.0735) rpy(pi,0,0)-> wrist_ft_sensor_frame -(0,0,0.0735) rpy(-pi,0,0)-> wrist_roll_link; the two compose to identity, so wrist_roll_link == wrist_roll joint frame", src: URDF, derived: true}
  hand_palm_joint:  {type: fixed, parent: wrist_roll_link, child: hand_palm_link, xyz: [0.012, 0.0, 0.1405], rpy: [0, 0, 3.14159265359], src: URDF}
  ee_tcp:           {type: fixed, parent: hand_palm_link, child: ee_tcp, xyz: [0, 0, 0.065], note: "TCP frame used by the authors", src: ILAB_USD}
  hand_camera_frame_joint: {type: fixed, parent: hand_palm_link, child: hand_camera_frame, xyz: [0.039, 0.0, -0.0045], rpy: [0, 0, 0], src: URDF}
  head_pan_joint:   {type: revolute, parent: torso_lift_link, child: head_pan_link, xyz: [0, 0, 0], rpy: [0, 0, 0], axis: [0, 0, 1],
                     limit: {lower: -3.84, upper: 1.75, velocity: 1.0, effort: 100.0}, src: URDF}
  head_tilt_joint:  {type: revolute, parent: head_pan_link, child: head_tilt_link, xyz: [0.02, 0.0, 0.0], rpy: [0, 0, 0], axis: [0, -1, 0],
                     limit: {lower: -1.57, upper: 0.52, velocity: 1.0, effort: 100.0}, note: "negative = look down", src: URDF}
  # gripper (HSR "HRH" hand: two rotary fingers, NOT prismatic; distal links are counter-rotated by a mimic so the pads stay ~parallel)
  hand_motor_joint: {type: revolute, parent: hand_palm_link, child: hand_motor_dummy_link, xyz: [0, 0, 0], axis: [1, 0, 0],
                     limit: {lower: -0.798, upper: 1.24, velocity: 1.0, effort: 100.0}, note: "the single actuated gripper DoF; 1.24 = fully open", src: URDF}
  hand_l_proximal_joint: {type: revolute, parent: hand_palm_link, child: hand_l_proximal_link, xyz: [-0.01675, -0.0245, -0.0175], axis: [1, 0, 0],
                          limit: {lower: -0.798, upper: 1.24, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_motor_joint}, src: URDF}
  hand_l_spring_proximal_joint: {type: revolute, parent: hand_l_proximal_link, child: hand_l_spring_proximal_link, xyz: [0, 0, 0], axis: [1, 0, 0],
                          limit: {lower: 0.0, upper: 0.698, velocity: 1.0, effort: 10.0}, note: "passive compliance spring", src: URDF}
  hand_l_mimic_distal_joint: {type: revolute, parent: hand_l_spring_proximal_link, child: hand_l_mimic_distal_link, xyz: [0, 0, 0.07], axis: [1, 0, 0],
                          limit: {lower: -0.698, upper: 0.0, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_l_spring_proximal_joint, multiplier: -1.0}, src: URDF}
  hand_l_distal_joint: {type: revolute, parent: hand_l_mimic_distal_link, child: hand_l_distal_link, xyz: [0, 0, 0], axis: [1, 0, 0],
                          limit: {lower: -1.24, upper: 0.798, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_motor_joint, multiplier: -1.0, offset: -0.087}, src: URDF}
  hand_l_finger_tip_frame_joint: {type: fixed, parent: hand_l_distal_link, child: hand_l_finger_tip_frame, xyz: [0.01675, 0.01865, 0.04289], rpy: [-1.57079632679, 0, 0], src: URDF}
  hand_r_proximal_joint: {type: revolute, parent: hand_palm_link, child: hand_r_proximal_link, xyz: [-0.01675, 0.0245, -0.0175], axis: [-1, 0, 0],
                          limit: {lower: -0.798, upper: 1.24, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_motor_joint}, src: URDF}
  hand_r_spring_proximal_joint: {type: revolute, parent: hand_r_proximal_link, child: hand_r_spring_proximal_link, xyz: [0, 0, 0], axis: [-1, 0, 0],
                          limit: {lower: 0.0, upper: 0.698, velocity: 1.0, effort: 10.0}, src: URDF}
  hand_r_mimic_distal_joint: {type: revolute, parent: hand_r_spring_proximal_link, child: hand_r_mimic_distal_link, xyz: [0, 0, 0.07], axis: [-1, 0, 0],
                          limit: {lower: -0.698, upper: 0.0, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_r_spring_proximal_joint, multiplier: -1.0}, src: URDF}
  hand_r_distal_joint: {type: revolute, parent: hand_r_mimic_distal_link, child: hand_r_distal_link, xyz: [0, 0, 0], axis: [-1, 0, 0],
                          limit: {lower: -1.24, upper: 0.798, velocity: 1.0, effort: 100.0}, mimic: {joint: hand_motor_joint, multiplier: -1.0, offset: -0.087}, src: URDF}
  hand_r_finger_tip_frame_joint: {type: fixed, parent: hand_r_distal_link, child: hand_r_finger_tip_frame, xyz: [0.01675, -0.01865, 0.04289], rpy: [1.57079632679, 0, 0], src: URDF}

arm_rest_pose_check:
  note: "all joints 0 -> hand_palm_link at (0.158, 0.078, 0.8255) in base_link; matches the authored USD rest pose"
  src: ILAB_USD
  derived: true

planner_joint_limits: # slower than URDF limits; what Toyota's own planner uses
  src: JLIM
  arm_lift_joint: {velocity: 0.15, acceleration: 0.15}
  arm_flex_joint: {velocity: 1.0, acceleration: 1.0}
  arm_roll_joint: {velocity: 1.0, acceleration: 1.0}
  wrist_flex_joint: {velocity: 1.0, acceleration: 1.0}
  wrist_roll_joint: {velocity: 1.0, acceleration: 1.0}
  hand_motor_joint: {velocity: 3.0, acceleration: 20.0}
  head_pan_joint: {velocity: 1.0, acceleration: 1.0}
  head_tilt_joint: {velocity: 1.0, acceleration: 1.0}

gripper:
  opening_width_formula: "width = 0.07*(sin(qL)+sin(qR)) + 2*0.002194, q = hand_motor + spring_proximal (GRIPDIST; 0.002194 = 0.0245 - (0.01865*cos(0.087) + 0.04289*sin(0.087)))"
  src: GRIPDIST
  width_at_hand_motor: {"1.24": 0.1368, "1.0": 0.1222, "0.5": 0.0715, "0.0": 0.0044, derived: true}
  authors_isaaclab_control: {type: binary, open_target: "soft upper limit of hand_l_proximal_joint (1.24)", close_target: "soft lower limit (-0.798)",
                             driven_joints: [hand_l_proximal_joint, hand_l_distal_joint, hand_r_proximal_joint, hand_r_distal_joint],
                             pd: {stiffness: 2.0, damping: 0.5, effort_limit: 200.0}, src: [ILAB_ACT, ILAB_CFG]}
  gazebo_grasp_plugin: {max_torque: 8.0, max_attach_weight: 1.2, note: "gazebo uses a grasp 'hack' that attaches the object", src: URDF}
  rl_sim_simplification: "model the pads as two boxes moving symmetrically along the palm y axis (width from the formula above); keep the real 0..0.137 m stroke"

# ---------------------------------------------------------------- arm actuators used by the authors
authors_isaaclab_arm_pd:
  src: ILAB_CFG
  stiffness: {arm_lift_joint: 900.0, arm_flex_joint: 2000.0, arm_roll_joint: 1000.0, wrist_flex_joint: 900.0, wrist_roll_joint: 900.0}
  damping:   {arm_lift_joint: 100.0, arm_flex_joint: 20.0, arm_roll_joint: 1.0, wrist_flex_joint: 100.0, wrist_roll_joint: 0.0}
  velocity_limit: {arm_lift_joint: 0.2, arm_flex_joint: 1.2, arm_roll_joint: 2.0, wrist_flex_joint: 1.5, wrist_roll_joint: 1.5}
  effort_limit: 10000.0
  solver: {position_iterations: 8, velocity_iterations: 4}
  arm_action_in_template_env: {type: RelativeJointPositionAction, scale: 0.1, src: ILAB_ENV}
  init_pose: {arm_lift_joint: 0.3, arm_flex_joint: -1.570796, arm_roll_joint: 0.0, wrist_flex_joint: 0.0, wrist_roll_joint: 0.0, torso_lift_joint: 0.15, hand_proximal: 0.75}

# ---------------------------------------------------------------- head / depth camera
head_camera:
  sensor: "ASUS Xtion PRO LIVE (head_rgbd_sensor)"
  mount: {joint: head_rgbd_sensor_joint, parent: head_tilt_link, child: head_rgbd_sensor_link, xyz: [-0.079796, 0.022, 0.215172], rpy: [-1.57079632679, 0.0, -1.57079632679],
          note: "child frame is an optical frame: z forward (= head_tilt_link +x), x right, y down", src: URDF}
  gazebo_model: {horizontal_fov: 1.047, width: 640, height: 480, clip: [0.1, 100.0], point_cloud_cutoff: [0.5, 9.2], update_rate_hz: 30, src: URDF}
  authors_fixed_head: {head_pan: 0.0, head_tilt_below_horizontal_deg: 30.0, head_tilt_joint_equiv: -0.5236,
                       note: "USD fixed joints head_pan_joint_fixed / head_tilt_joint_fixed; localRot1 of the tilt joint = quat(w 0.9659, y -0.2588)", src: ILAB_USD}
  camera_pose_in_base_link_at_torso0: {xyz: [0.0585, 0.022, 0.9782], optical_axis: [0.866, 0.0, -0.5], note: "add torso_lift (= 0.5*arm_lift) to z", derived: true}
  authors_tiled_depth_camera:
    src: ILAB_CFG
    width: 87
    height: 58
    focal_length_mm: 24.0
    horizontal_aperture_mm: 58.0
    clipping_range: [0.1, 10.0]
    data: depth (distance to image plane)
    fx_px: 36.0        # derived: 24/58*87, square pixels
    fy_px: 36.0        # derived
    cx_px: 43.5        # derived
    cy_px: 29.0        # derived
    hfov_deg: 100.8    # derived: 2*atan(29/24)
    vfov_deg: 77.7     # derived
    intrinsics_640x480: [[264.8276, 0, 320], [0, 264.8276, 240], [0, 0, 1]]
  paper: {resolution: [87, 58], rate_hz: 10, noise: "uniform U(-0.1, 0.1) m"}

teacher_height_scan:
  src: ILAB_CFG
  pattern: {type: grid, resolution: 0.16, size: [1.6, 1.6], points: 121, note: "11x11, flattened"}
  offset_from_base_footprint: [0.8, 0.0, 20.0]
  ray_alignment: yaw
  targets: ["/World/ground (IsaacLab RayCaster: static mesh only)"]

lidar_raycaster: {src: ILAB_CFG, model: "Hokuyo UST-20LX", horizontal_fov_deg: [45, 315], horizontal_res_deg: 1.0, max_distance: 60.0, note: "real sensor 0.25 deg, downsampled"}

# ---------------------------------------------------------------- task objects used by the authors
task_objects:
  pick_cube: {size: 0.075, mass: 0.3, restitution: 0.0, friction_combine: max, src: ILAB_CUBE}
  dynamic_cylinder: {radius: 0.15, height: 0.4, centre_z: 0.5, mass: 1.0e8,
                     motion: "prismatic x/y joints driven by PD (stiffness 1000, damping 100), velocity limit 0.5 m/s; z locked",
                     src: [ILAB_CYL, ILAB_CFG]}

# ---------------------------------------------------------------- collision approximations (per URDF link frame)
# Collision meshes (hsrb_meshes) are not in the description repo; these come from the authors' USD (convex hulls)
# via usd-core: AABB in the link frame and a principal-axis capsule fit (98th percentile radius, conservative).
collision:
  src: ILAB_USD
  base_link:        {shape: cylinder, radius: 0.219, z: [0.012, 0.705], aabb: [[-0.218, -0.217, 0.012], [0.218, 0.217, 0.705]]}
  bumpers:          {shape: cylinder_ring, radius: 0.228, z: [0.0215, 0.037]}
  base_range_sensor: {aabb: [[0.147, -0.020, 0.172], [0.188, 0.020, 0.209]]}
  torso_lift_link:  {aabb: [[-0.115, -0.069, -0.594], [0.039, 0.069, -0.039]], capsule: {a: [-0.046, 0.002, -0.150], b: [-0.040, 0.006, -0.484], r: 0.111}}
  head_pan_link:    {aabb: [[-0.060, -0.062, -0.050], [0.045, 0.062, 0.025]], sphere: {c: [-0.007, -0.001, -0.025], r: 0.066}}
  head_tilt_link:   {head_aabb: [[-0.150, -0.108, -0.026], [0.044, 0.110, 0.250]], tablet_aabb: [[-0.095, -0.100, 0.089], [-0.057, 0.100, 0.204]],
                     xtion_aabb: [[-0.113, -0.091, 0.185], [-0.077, 0.090, 0.228]], capsule: {a: [-0.078, -0.004, 0.143], b: [-0.040, 0.002, 0.081], r: 0.122}}
  arm_lift_link:    {aabb: [[0.047, -0.075, -0.140], [0.177, 0.143, 0.037]], capsule: {a: [0.114, 0.061, -0.031], b: [0.092, 0.001, -0.064], r: 0.108}}
  arm_flex_link:    {aabb: [[-0.039, -0.049, -0.037], [0.037, 0.066, 0.236]], capsule: {a: [-0.002, 0.006, 0.166], b: [-0.002, -0.005, 0.036], r: 0.074}}
  arm_roll_link:    {aabb: [[-0.044, -0.049, -0.108], [0.032, 0.060, 0.028]], sphere: {c: [-0.006, 0.006, -0.042], r: 0.079}}
  wrist_flex_link:  {shape: cylinder, radius: 0.017, length: 0.04, centre: [0, 0, 0.03], axis: z, src: URDF}
  wrist_roll_link:  {aabb: [[-0.047, -0.051, 0.048], [0.032, 0.051, 0.140]], note: "converted from the USD wrist_ft_sensor_frame body: (x, -y, 0.0735 - z)", derived: true}
  hand_palm_region_in_wrist_roll_link: {aabb: [[-0.006, -0.030, 0.093], [0.030, 0.030, 0.1405]], derived: true}
  hand_l_spring_proximal_link: {aabb: [[-0.002, -0.012, -0.009], [0.039, 0.008, 0.076]], capsule: {a: [0.019, -0.002, 0.011], b: [0.017, -0.002, 0.055], r: 0.021}}
  hand_l_distal_link: {aabb: [[-0.003, -0.016, -0.004], [0.036, 0.018, 0.039]]}
  hand_r_spring_proximal_link: {aabb: [[-0.002, -0.008, -0.006], [0.039, 0.012, 0.077]], capsule: {a: [0.018, 0.002, 0.015], b: [0.017, 0.002, 0.056], r: 0.021}}
  hand_r_distal_link: {aabb: [[-0.003, -0.018, -0.004], [0.036, 0.004, 0.039]]}
  drive_wheels: {shape: cylinder, radius: 0.04, length: 0.03, src: URDF}
  casters: {shape: sphere, radius: 0.03, src: URDF}
  self_collision_groups: "hsr-project/hsrb_description: robots/collision_pair_hsrb.xml @ 90d003ff2a9dce6b1c6eda374da93e151ec463cb (base, torso_lift, head_pan, head_tilt, arm_lift, arm_flex, arm_roll, wrist_flex, wrist_roll, gripper)"

link_masses: # URDF inertial masses (kg)
  src: URDF
  base_roll_link: 10.239
  torso_lift_link: 3.421
  head_pan_link: 0.572
  head_tilt_link: 2.124
  arm_lift_link: 1.276
  arm_flex_link: 1.339
  arm_roll_link: 0.248
  wrist_flex_link: 0.681
  wrist_roll_link: 0.762
  hand_palm_link: 0.15
  hand_l_spring_proximal_link: 0.0436
  hand_l_distal_link: 0.0277
  hand_r_spring_proximal_link: 0.0440
  hand_r_distal_link: 0.0209

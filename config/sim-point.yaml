# lasercal: the simulated cell with a single-point laser (lasercald -c
# config/sim-point.yaml --calibrate): the paper's simulated cell (lc_synth_cell
# "paper-sim-point") whose hand carries a point laser (a ray) in place of the
# line laser. The format is config/sim.yaml's (its header documents every
# key); what differs:
#   cell.laser: point                     line (default) | point: the laser on the hand
#   cell.laser_in_hand: {point: [x, y, z], direction: [x, y, z]}
#                                         a point laser's ray in the flange frame: a point
#                                         on it (mm) and its emission direction (made unit;
#                                         the point is moved along the ray to its foot)
# The run detects the spot in each frame (src/detect/spot.c), records
# spot: [u, v] per sample (dataset laser: point) and solves for the ray.
# plan.optimise and plan.target_mm are line-laser features (their
# Cramer-Rao model is the stripe's) and are refused with a point laser.
lasercal_config: 1

# The nominal cell: the paper's simulated cell (Section IV-A, lc_synth_cell
# "paper-sim-point") as an integrator would write it down: camera ~15 mm and
# ~1.5 deg off, planes ~5-8 mm and the ray ~3 mm and ~1 deg off. The true
# cell is in camera.options below.
cell:
  laser: point
  camera:
    image_size: [640, 480]
    fu: 1000.0
    fv: 1000.0
    u0: 320.0
    v0: 240.0
    zyx_deg: [-89.0, -11.5, -171.0]      # truth [-90, -10, -170]
    t: [500.0, 165.0, 440.0]             # truth [510, 151, 430]
  laser_in_hand:                         # truth: foot [12.17, -19.65, 57.66], direction [0.980, 0.020, -0.200]
    point: [10.0, -18.0, 60.0]
    direction: [0.97, 0.0, -0.22]
  working_planes:
    - a: [45.0, 35.0, -160.0]            # truth [48.68, 31.47, -153.81]
    - a: [150.0, 140.0, -170.0]          # truth [152.41, 138.34, -163.92]
    - a: [-2.0, 12.0, 35.0]              # truth [-4.0, 8.40, 29.80]
  plane_change: stations                 # the simulated planes change by themselves

camera:
  driver: sim
  options:
    cell: paper-sim-point
    exposure: 180
    spot_sigma: 2.0
    background: 12
    noise: 1.5
    bits: 8
    seed: 1

robot:
  driver: sim
  options:
    hand_noise_mm: 0.02                  # a well-kept industrial arm
    hand_noise_deg: 0.005
    motion_time: false                   # no waiting: the whole run takes seconds
    settle_s: 0.0
    seed: 1

# The simulated arm's accuracy (its robot: options below), as a real cell's
# config would state its robot's: the errors-in-variables model uses it.
solver:
  hand_sigma_mm: 0.02
  hand_sigma_deg: 0.005

plan:
  groups: 3
  directions: 3
  steps: 3
  step_mm: auto
  speed_mm_s: 100
  settle_timeout_s: 10
  laser_off_frame: true                  # the spot detected against a laser-off frame
  capture_retries: 2

# A TX60L-like arm: shoulder 375 mm above the base, 400 + 450 mm arm, 70 mm
# wrist to flange: 920 mm reach of the flange. (A TX60's 670 mm does not reach
# the paper-sim cell: its plane-0 poses lie up to 700 mm from the shoulder.)
# The box keeps the flange above the lowest working plane and clear of the
# floor; tests/unit/test_config.c checks that the paper-sim plan fits inside.
safety:
  box:
    min: [200.0, -300.0, 80.0]
    max: [850.0, 450.0, 700.0]
  reach:
    centre: [0.0, 0.0, 375.0]
    radius_mm: 920.0
  max_speed_mm_s: 250

output:
  dataset_dir: lasercal-dataset
  result: lasercal-result.yaml

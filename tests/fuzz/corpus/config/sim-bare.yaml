lasercal_config: 1
cell:
  camera:
    image_size: [640, 480]
    fu: 1000.0
    fv: 1000.0
    u0: 320.0
    v0: 240.0
    zyx_deg: [-89.0, -11.5, -171.0]
    t: [500.0, 165.0, 440.0]
  laser_in_hand:
    a: [10.0, 15.0, 45.0]
  working_planes:
    - a: [45.0, 35.0, -160.0]
    - a: [150.0, 140.0, -170.0]
    - a: [-2.0, 12.0, 35.0]
  plane_change: stations
camera:
  driver: sim
  options:
    cell: paper-sim
    camera:
      k1: -0.15
      k2: 0.05
    exposure: 180
    stripe_sigma: 1.5
    background: 12
    noise: 1.5
    bits: 8
    seed: 1
robot:
  driver: sim
  options:
    hand_noise_mm: 0.02
    hand_noise_deg: 0.005
    motion_time: false
    settle_s: 0.0
    seed: 1
plan:
  groups: 3
  directions: 3
  steps: 3
  step_mm: auto
  speed_mm_s: 100
  settle_timeout_s: 10
  laser_off_frame: false
  capture_retries: 2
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

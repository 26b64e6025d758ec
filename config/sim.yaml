# lasercal: the built-in simulated cell (compiled into lasercald; used when no
# -c FILE is given and /etc/lasercal/lasercald.yaml does not exist).
#
# ---------------------------------------------------------------------------
# Configuration format, version 1 (shared by every lasercald config file)
#
# Lengths in mm, angles in degrees, times in seconds, image values in DN.
# Unknown keys are errors everywhere, also inside driver options; every error
# names FILE:LINE and the dotted key (e.g. "cell.camera.fu").
#
# lasercal_config: 1                      required, the format version
# cell:                                   required: the NOMINAL cell, for planning
#   camera:                               (the integrator's rough numbers)
#     image_size: [w, h]                  required, px
#     fu, fv: 1000.0                      required, px
#     skew: 0.0                           optional (K[0][1] = skew * fu), |skew| <= 1
#     u0, v0: 320.0                       required, px, inside the image
#     k1, k2, p1, p2: 0.0                 optional, the paper's inverse model (doc/architecture.md);
#                                         must not fold the image
#     zyx_deg: [theta, phi, varphi]       required, R_BC = Rz Ry Rx
#     t: [x, y, z]                        required, t_BC, mm (p_B = R_BC p_C + t_BC)
#   laser_in_hand: {a: [x, y, z]}         required, laser plane in the flange frame, a = d n
#   working_planes:                       required, 1..16 plane poses in the base frame,
#     - a: [x, y, z]                      in the order the run visits them
#       extent: {min: [x, y, z],          optional, mm: a base-frame box bounding the plane's
#                max: [x, y, z]}          surface; the predicted stripe is cut where it leaves
#                                         it (the floor beyond is not the stripe); default no cut
#   plane_change: operator                optional: operator (default; the run pauses and
#                                         prompts at each plane change) | stations (the
#                                         plane poses are fixed stations, no pause)
# camera:                                 required
#   driver: sim                           sim | files | v4l2 (see config/lasercald.yaml)
#   options: {...}                        the driver's own keys, see below
#   laser_color: white                    white | red | green | blue: a coloured laser in a
#                                         colour camera's frames is told from white light by
#                                         its colour (grey cameras ignore it)
#   search_band_px: auto                  px, >= 0: the detector looks within this of the
#                                         stripe the nominal cell predicts for each pose;
#                                         auto = a quarter of the image diagonal, 0 = everywhere
#   running_estimate: true                once the poses recorded determine the cell, predict
#                                         the stripe from its estimate in a narrower band
#                                         (earned per plane; nominal until then)
# robot:                                  required
#   driver: sim                           sim | staubli (protocol v1 over TCP or serial; see config/lasercald.yaml)
#   options: {...}
# plan:                                   optional, the paper's motion shape (Section IV-B)
#   groups: 3                             M hand orientations per plane, 1..64
#   directions: 3                         N translation directions per orientation, 1..3
#   steps: 3                              K steps per direction, 1..1000
#   step_mm: auto                         > 0, or auto: as long as the view and envelope allow
#   speed_mm_s: 50                        > 0, <= safety.max_speed_mm_s (default min(50, that))
#   settle_timeout_s: 10                  > 0
#   angular_speed_deg_s: 90               1..1000: orientation change, for --plan's predicted robot time
#   settle_s: 0.3                         0..60: settling expected after a move, for the same
#   order: travel                         travel: each plane's poses in the order of least robot time;
#                                         design: as designed (plane, group, start, directions)
#   target_mm: 0                          > 0: the plan of least robot time (up to 2 more groups, no
#                                         more poses, steps shortened) predicting this positioning
#                                         error (worst plane) or better; 0 off
#   laser_off_frame: true                 also capture a laser-off frame per pose (the detector
#                                         sees the difference; the dataset keeps both)
#   capture_retries: 2                    0..100: a frame without a stripe is retried, then skipped
#   optimise: false                       the motion shape (laser tilt, stripe azimuth, step, directions)
#                                         with the smallest predicted positioning error (lasercald --plan)
#   pixel_sigma: 0.1                      px: the stripe-point noise the predicted uncertainty assumes
#                                         while solver.pixel_sigma is 0; a plan the bound cannot
#                                         determine is refused before anything moves
# safety:                                 required, no defaults: every pose is checked before
#   box: {min: [x, y, z], max: [x, y, z]} the robot moves. Flange positions, base frame, mm;
#   reach: {centre: [x, y, z],            min < max per axis; |flange - centre| <= radius_mm
#           radius_mm: r}
#   max_speed_mm_s: 250                   > 0
# output:                                 optional
#   dataset_dir: lasercal-dataset         where the run records its dataset
#   result: lasercal-result.yaml          the result file (the previous one kept as .prev)
# verify:                                 optional: lasercald --verify, lasercalctl verify
#   poses: 6                              1..1000 poses spread evenly over the calibration plan
#   plane: N                              the plane checked; default every plane with
#                                         plane_change: stations, else the plan's last one
#   drift_px: 1.0                         RMS stripe residual (px) that flags drift, >= 0.01
#   drift_mm: 0.5                         RMS error in the working plane (mm) that flags
#                                         drift; 0 = px limit only
# solver:                                 optional, the estimator of --calibrate and the service
#   hand_sigma_mm: 0                      0..100: the robot's hand position accuracy, 1 sigma per
#   hand_sigma_deg: 0                     axis; 0..10 deg its orientation accuracy, for the
#                                         errors-in-variables refinement (a correction of every
#                                         hand pose). Both 0 (the default): estimated from the
#                                         data (doc/solver.md); --plan then assumes typical
#                                         figures (0.02 mm, 0.005 deg) and says so
#   pixel_sigma: 0                        0..100 px stripe-point noise; 0 = estimated from the data
#   robust_loss: false                    Cauchy loss on the stripe points (outliers)
# service:                                optional, lasercald -n only (doc/service.md)
#   idle_timeout_s: 60                    1..86400: a control-socket client silent this long
#                                         (and waiting for no reply) is closed
#   keep_runs: 10                         datasets of the newest N calibration runs (and N
#                                         verify runs) kept after each run; 0 = keep all
#   keep_mb: 0                            MB budget for the datasets together, oldest removed
#                                         first; 0 = off. Never removed: the datasets behind
#                                         results/current.yaml and current.yaml.prev, and the
#                                         newest one of each kind (the run just ended)
#
# Camera driver "sim" options (all optional): renders the TRUE scene.
#   cell: paper-sim                       a named synthetic cell (paper-sim | paper-real, -point) as the
#                                         truth; without it the truth is the nominal cell above
#   camera: {...}, laser_in_hand: {a},    overrides of the true cell, same keys as cell: above
#   working_planes: [...]                 (each key optional; working_planes replaces the list)
#   exposure: 180                         stripe peak amplitude, DN
#   stripe_sigma: 1.5                     stripe profile sigma, px (0.3..20)
#   spot_sigma: 2.0                       a point laser's spot sigma, px (0.5..20; cell: paper-sim-point)
#   background: 12                        ambient level, DN
#   noise: 1.5                            additive Gaussian sensor noise sigma, DN
#   speckle: 0.0                          multiplicative speckle contrast on the laser light
#   blur: 0.0                             optical blur sigma, px
#   bits: 8                               8 | 16
#   hand_noise_mm: 0.02, hand_noise_deg: 0.005
#                                         the true hand pose = the arm's pose perturbed by this
#                                         (per axis sigma; deterministic in seed and pose index),
#                                         for an arm that is not the sim robot. Default: the sim
#                                         robot's own keys when it is the arm, else 0.
#   seed: 1                               0..2^64-1
#   no_stripe_poses: [i, ...]             poses (their index in the run's plan, 0-based) whose
#                                         stripe is hidden, as if occluded (tests of the retry path)
#   fail_after_frames: 0                  fault injection: after N frames every capture fails as
#                                         a vanished device does (exit 3); 0 = never
#   frame_time_s: 0.0                     a capture takes at least this long (s), as a real
#                                         camera's exposure and readout do
#   reflection_px: 0                      a distractor: the stripe's specular reflection this far
#   reflection_gain: 2.5                  to its left, gain x exposure bright, from pose
#   reflection_from_pose: 0               reflection_from_pose of the plan on; 0 px = none
# Camera driver "files" options: replays recorded frames (PGM/PPM/PNG/JPEG) in name order.
#   dir: PATH                             required
#   loop: false                           start again after the last frame (else an error)
# Robot driver "sim" options (all optional): reports the commanded poses exactly.
#   hand_noise_mm: 0.02, hand_noise_deg: 0.005
#                                         the arm's positioning error; not in the pose read back
#                                         (what the controller believes): the simulated cell
#                                         applies it to the pose the sim camera renders
#   motion_time: false                    simulate the move duration at the commanded speed
#   settle_s: 0.0                         extra settling time after each move (with motion_time)
#   seed: 1                               jitter of the settling time
# ---------------------------------------------------------------------------
lasercal_config: 1

# The nominal cell: the paper's simulated cell (Section IV-A, lc_synth_cell
# "paper-sim") as an integrator would write it down from drawings and a tape
# measure: camera ~15 mm and ~1.5 deg off, planes and laser ~5-8 mm off, no
# distortion known. The true cell is in camera.options below.
cell:
  camera:
    image_size: [640, 480]
    fu: 1000.0
    fv: 1000.0
    u0: 320.0
    v0: 240.0
    zyx_deg: [-89.0, -11.5, -171.0]      # truth [-90, -10, -170]
    t: [500.0, 165.0, 440.0]             # truth [510, 151, 430]
  laser_in_hand:
    a: [10.0, 15.0, 45.0]                # truth [8.73, 17.48, 43.65]
  working_planes:
    - a: [45.0, 35.0, -160.0]            # truth [48.68, 31.47, -153.81]
    - a: [150.0, 140.0, -170.0]          # truth [152.41, 138.34, -163.92]
    - a: [-2.0, 12.0, 35.0]              # truth [-4.0, 8.40, 29.80]
  plane_change: stations                 # the simulated planes change by themselves

camera:
  driver: sim
  options:
    cell: paper-sim
    camera:                              # the true lens has distortion the nominal cell lacks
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
  laser_off_frame: false                 # the simulated background is flat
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

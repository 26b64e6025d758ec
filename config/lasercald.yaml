# lasercal: example configuration of a real cell. Copy to
# /etc/lasercal/lasercald.yaml, edit, then check it without moving anything:
#     lasercald --check-config -c /etc/lasercal/lasercald.yaml
#
# The format (every key, its unit, range and default) is documented in
# lasercald.yaml(5) and at the top of config/sim.yaml. In short: lengths mm, angles deg, times s; unknown keys
# are errors; every error names FILE:LINE and the dotted key.
#
# This cell: a Staubli TX60 on a CS8C controller running the lasercal VAL3
# server, reached over Ethernet; a 1280x1024 monochrome USB3 camera on a
# tripod looking at the table; a line laser module bolted to the flange; the
# calibration plate is put down by hand in three poses (operator plane change).
lasercal_config: 1

# The NOMINAL cell: rough numbers from the drawings and a tape measure. The
# plan is made from them, so they only need to put the stripes in view
# (camera position within a few cm, angles within a few degrees).
cell:
  camera:
    image_size: [1280, 1024]
    fu: 1270.0          # focal length / pixel pitch: 8.5 mm lens, 6.7 um pixels
    fv: 1270.0
    u0: 640.0           # the image centre until calibrated
    v0: 512.0
    zyx_deg: [152.0, -21.0, -153.0]   # R_BC = Rz Ry Rx: camera axes in the base frame
    t: [465.0, 135.0, 90.0]           # camera centre in the base frame, mm
  laser_in_hand:
    a: [-3.0, 14.0, 42.0]             # laser plane in the flange frame: a = d n, mm
  working_planes:                     # the plate poses, in the order the run asks for them
    - a: [0.0, -1.8, -80.0]
    - a: [5.1, -23.1, -118.2]
    - a: [25.4, 17.3, -175.3]
  plane_change: operator              # the run pauses and prompts before each new plate pose

camera:
  driver: v4l2
  laser_color: white                  # red | green | blue with a colour camera (RGB24, Bayer): told from white light by colour
  search_band_px: auto                # look within this of the stripe the cell: section predicts (auto: a quarter of the diagonal)
  running_estimate: true              # once the poses recorded determine the cell, look near the stripe its estimate predicts
  options:
    device: /dev/v4l/by-id/usb-The_Imaging_Source_Europe_GmbH_DMK_33UX174_12345678-video-index0
    size: [1280, 1024]                # the device must accept exactly this (S_FMT is checked)
    pixel_format: Y16                 # 16-bit grey; GREY for 8-bit; also Y10, Y12, YUYV, UYVY (luma), MJPG (decoded),
                                      # RGB24, BGR24, Bayer SRGGB8/SBGGR8/SGRBG8/SGBRG8 (and 10/12/16-bit forms: colour)
    fps: 15                           # frame interval (S_PARM); omit to keep the device's
    controls:                         # set at open in this order, read back, logged; a missing one is an error
      auto_exposure: 1                # "Auto Exposure" 1 = manual (V4L2_EXPOSURE_MANUAL): before the time
      exposure_time_absolute: 80      # in 100 us units: 8 ms, the laser dominates the ambient light
      gain: 0
    buffers: 4                        # 2..32 mmap buffers; frames exposed before the robot settled are dropped
    timeout: 2.0                      # s to wait for a fresh frame, then a camera error

# A GigE Vision (or USB3 Vision) camera instead: this section, uncommented, in
# place of the one above (lasercald.yaml(5), "camera: driver aravis"; take one
# frame to check it: lasercald --capture -c FILE -o first.png --detect).
#camera:
#  driver: aravis                     # through libaravis 0.8
#  options:
#    device: Basler-23456789          # as arv-tool-0.8 lists it; or its serial number, or its IP address
#    size: [1280, 1024]               # Width, Height: the camera must set exactly this
#    pixel_format: Mono12             # 16-bit images, largest value 4095; Mono8/10/16, Bayer*, RGB8 (as luma)
#    exposure_us: 8000                # ExposureTime: the laser dominates the ambient light
#    gain: 0                          # Gain, in the camera's units (dB)
#    black_level: 0
#    frame_rate: 15                   # AcquisitionFrameRate
#    trigger: software                # triggered after the arm settled: fresh by construction
#    packet_size: 8192                # jumbo frames on the camera's own port (or: auto, negotiated)
#    packet_delay_ns: 0               # GevSCPD: raise it if a switch or the host drops packets
#    packet_resend: true              # ask the camera again for lost packets
#    timeout: 2.0                     # s per frame; then a timeout, or "the camera is gone"
#    retries: 3                       # incomplete frames triggered again before a capture fails
#    features:                        # any GenICam feature, in this order, read back and logged
#      ExposureAuto: "Off"
#      GainAuto: "Off"

robot:
  driver: staubli
  options:
    transport: tcp
    host: 192.168.10.254              # the CS8C's J205 Ethernet port
    port: 5653                        # the socket the VAL3 server listens on (its socket config)
    keepalive: true
    laser_output: 1                   # the digital output powering the laser (DOUT 1)
    max_speed: 250                    # mm/s: the controller-side limit, checked before MOVL
    timeouts:
      reply: 1.0                      # protocol v1: 1 s per reply
      retries: 3                      # then the link is declared down
      reconnect: 10                   # s allowed to reconnect (only to STOP and switch the laser off)
      connect: 3

plan:
  groups: 3                           # M hand orientations per plane
  directions: 3                       # N translation directions
  steps: 3                            # K steps per direction
  step_mm: auto                       # as long as the field of view and the envelope allow
  speed_mm_s: 50                      # slow: people are around the cell during commissioning
  settle_timeout_s: 10
  laser_off_frame: true               # a background frame per pose, subtracted before detection
  capture_retries: 2
  optimise: false                     # true: the shape with the smallest predicted positioning error
  pixel_sigma: 0.1                    # px, the point noise --plan's predicted uncertainty assumes

# The envelope every planned pose is checked against before the robot moves.
# TX60: shoulder 375 mm above the base, 670 mm flange reach (the plan above
# stays within 590 mm of the shoulder: lasercald --check-config says so). The
# box keeps the flange above the plate (the highest plate pose is ~80 mm below
# the base origin) and short of the camera tripod's legs (x > 550).
safety:
  box:
    min: [150.0, -400.0, -60.0]
    max: [550.0, 400.0, 500.0]
  reach:
    centre: [0.0, 0.0, 375.0]
    radius_mm: 670.0
  max_speed_mm_s: 250

output:
  dataset_dir: /var/lib/lasercal/dataset
  result: /var/lib/lasercal/lasercal-result.yaml

# lasercald --verify / lasercalctl verify (the daily timer): a few poses of the
# plan compared with the calibration, no solve. Which plane: with plane_change:
# operator the last plane of the plan, where the calibration leaves the cell.
verify:
  poses: 6
  drift_px: 1.0           # RMS stripe residual that flags drift, px
  drift_mm: 0.5           # RMS positioning error across the stripe, mm (0: off)

# The estimator (every key optional; see config/sim.yaml). With the arm's
# absolute accuracy over the calibration volume the refinement corrects every
# hand pose (errors-in-variables) instead of taking the controller's readback
# as exact; 0, 0 is the paper's estimator.
solver:
  hand_sigma_mm: 0.0      # 1 sigma per axis, mm
  hand_sigma_deg: 0.0     # 1 sigma per axis, deg
  pixel_sigma: 0          # stripe-point noise, px; 0 = estimated from the data
  robust_loss: false      # Cauchy loss on the stripe points (reflections, spatter)
  camera_model: paper     # paper (eq. 1) or opencv: OpenCV's plumb_bob, exact OpenCV/ROS files

# lasercald -n only (see config/sim.yaml, doc/service.md): idle control-socket
# clients are closed; after each run older datasets are removed (never the ones
# behind results/current.yaml and current.yaml.prev), each removal logged.
service:
  idle_timeout_s: 60      # s a silent client is kept
  keep_runs: 10           # datasets of the newest N runs kept (0: all)
  keep_mb: 0              # MB budget for the datasets together (0: off)

# lasercald inside the VM test's guest (tests/e2e/vm_v4l2.sh): the simulated
# cell of config/sim.yaml seen through vivid's looped capture device, the arm
# behind staubli-emu on the host over the guest's first extra UART. Test A
# uses only the camera section; test B runs a whole --calibrate with it.
# tests/vm/world-camera.yaml replaces the camera section for the feeder
# (the true scene it renders), everything else is shared.
lasercal_config: 1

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
  driver: v4l2
  options:
    device: /dev/video0                  # vivid capture, input 3 (HDMI) looped from /dev/video1
    size: [640, 480]
    pixel_format: YUYV
    buffers: 4
    timeout: 10                          # s per frame: TCG is slow
    controls:
      loop_video: 1                      # capture shows what the output is fed
      osd_text_mode: 2                   # no text drawn over the frame

robot:
  driver: staubli
  options:
    transport: serial
    device: /dev/ttyS1                   # a real 8250 in the guest, a pty on the host
    baud: 115200

# A small plan: 3 planes x 3 orientations x (start + 3 directions x 1 step).
plan:
  groups: 3
  directions: 3
  steps: 1
  step_mm: auto
  speed_mm_s: 200
  settle_timeout_s: 30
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
  dataset_dir: /tmp/lasercal-dataset
  result: /tmp/lasercal-result.yaml

lasercal_config: 1
cell:
  camera:
    image_size: [1280, 1024]
    fu: 1270.0
    fv: 1270.0
    u0: 640.0
    v0: 512.0
    zyx_deg: [152.0, -21.0, -153.0]
    t: [840.0, 135.0, -10.0]
  laser_in_hand:
    a: [-3.0, 14.0, 42.0]
  working_planes:
    - a: [0.0, -4.0, -180.0]
    - a: [10.0, -45.0, -230.0]
    - a: [47.0, 32.0, -325.0]
  plane_change: operator
camera:
  driver: v4l2
  options:
    device: /dev/v4l/by-id/usb-The_Imaging_Source_Europe_GmbH_DMK_33UX174_12345678-video-index0
    size: [1280, 1024]
    pixel_format: Y16
    fps: 15
    controls:
      auto_exposure: 1
      exposure_time_absolute: 80
      gain: 0
    buffers: 4
    timeout: 2.0
robot:
  driver: staubli
  options:
    transport: tcp
    host: 192.168.10.254
    port: 5653
    keepalive: true
    laser_output: 1
    max_speed: 250
    timeouts:
      reply: 1.0
      retries: 3
      reconnect: 10
      connect: 3
plan:
  groups: 3
  directions: 3
  steps: 3
  step_mm: auto
  speed_mm_s: 50
  settle_timeout_s: 10
  laser_off_frame: true
  capture_retries: 2
safety:
  box:
    min: [150.0, -400.0, -120.0]
    max: [650.0, 400.0, 500.0]
  reach:
    centre: [0.0, 0.0, 375.0]
    radius_mm: 670.0
  max_speed_mm_s: 250
output:
  dataset_dir: /var/lib/lasercal/dataset
  result: /var/lib/lasercal/lasercal-result.yaml

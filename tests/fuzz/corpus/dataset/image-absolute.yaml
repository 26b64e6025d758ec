lasercal_dataset: 1
laser: line
image_size: [640, 480]
samples:
  - plane: 0
    group: 0
    direction: -1
    step: 0
    hand_R: [1, 0, 0, 0, 1, 0, 0, 0, 1]
    hand_t: [512.0, 140.0, 230.0]
    image: /etc/passwd

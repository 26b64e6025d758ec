lasercal_dataset: 1
laser: line
image_size: [64, 48]
samples:
  - plane: 0
    group: 0
    direction: -1
    step: 0
    hand_R: [1, 0, 0, 0, 1, 0, 0, 0, 1]
    hand_t: [512.0, 140.0, 230.0]
    points: [[101.25, 230.50], [102.25, 230.75]]

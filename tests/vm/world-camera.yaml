# The VM test's world (tests/e2e/vm_v4l2.sh, test B): the camera section the
# feeder (lasercal-v4l2feed feed --world) reads in place of lasercald's. The
# sim driver renders the true cell of config/sim.yaml at the pose the
# emulated arm reports, with a well-kept arm's positioning error.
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
    hand_noise_mm: 0.02
    hand_noise_deg: 0.005
    seed: 1

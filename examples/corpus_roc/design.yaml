# The worked example of docs/howto/build-a-corpus.md: healthy gears and a cracked pinion tooth
# at three crack severities and three speeds, with accelerometer noise, for a detector's ROC.
name: corpus_roc
description: >-
  Healthy pair and a cracked pinion tooth (tooth 0, severities 0.1, 0.2, 0.4: the loss of mesh
  stiffness at the pitch point) at three mesh frequencies, constant load, noisy accelerometers.
duration: 1.0
seed: 2026
replicates: 4
factors:
  speed: [0.7, 0.9, 1.1]
  fault: [none, pinion_crack]
  severity: [0.1, 0.2, 0.4]
  tooth: [0]
sensors:
  daq_rate: 25600
  accel_noise_density: 5.0
  channels: [pinion_accel_x, pinion_accel_y, mesh_force]
split: {by: seed, train: 0.5, validation: 0.25, test: 0.25}

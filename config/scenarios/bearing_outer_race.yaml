# An outer-race defect on the pinion bearing that grows: its impulses (one per BPFO, seeded
# random slip) get stronger and the spall wider (docs/explanation/bearings.md).
name: bearing_outer_race
description: pinion bearing outer-race defect, severity 0 -> 200 N and size 0.18 -> 0.7 mm
duration: 10.5
update_interval: 0.01
initial:
  omega_h: 0.5
  pinion_bearing_outer_severity: 0.0
  pinion_bearing_outer_size: 0.000178
timeline:
  pinion_bearing_outer_severity:
    - {t: 0.5, ramp_to: 200.0, over: 10.0}
  pinion_bearing_outer_size:
    - {t: 0.5, ramp_to: 0.00071, over: 10.0}

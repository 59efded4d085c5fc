# The physics pick trial of each chosen mask's pick pose (binpick/trial/suction.py).
settle_steps: 240  # the rebuilt scene settles for 1 s (1/240 s steps)
settle_tolerance_mm: 3.0  # objects moving more while settling are reported
approach_distance_mm: 50.0  # the cup comes in along the approach vector from 5 cm out
seal_angle_deg: 25.0  # the surface may tilt this far from the approach and still seal
cup_radius_mm: 10.0  # the suction cup: the surface under its disc must be flat to seal
seal_flatness_mm: 2.0  # largest plane-fit RMS of the surface under the cup that seals
holding_force_weights: 3.0  # the cup holds three times the object's weight
lift_height_mm: 100.0
lift_steps: 240  # the 10 cm rise takes 1 s
hold_steps: 120  # then 0.5 s held still
lifted_tolerance_mm: 10.0  # lifted: risen at least 9 cm
max_disturbance_mm: 20.0  # a lift that moves another object farther drags it along: a failure
density_kg_m3: 1000.0  # object mass from the mesh volume
figure_frames: 3  # frames of the before/after-lift figure (reports/<dataset>/trial_lifts_<configuration>.png)

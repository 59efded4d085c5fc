# Synthetic bricks in a bin (schema binpick.core.config.SynthConfig; every field is listed here).
# World frame: z up, origin at the centre of the bin floor. Lengths in metres.
out_dir: data/synthetic_bricks    # the dataset folder it writes, relative to the project root
format: sileane                   # sileane (read by dataset=synthetic_bricks) or bop (read by dataset=bop
                                  # dataset.root=<out_dir>/test; layout: binpick/data/bop.py)
seed: 0
n_scenes: 30
width: 640                       # image size, pixels
height: 480
focal_px: 1000.0                 # fx = fy; principal point at the image centre
camera_location_m: [0.0, -0.11, 1.0]
camera_tilt_deg: 3.0             # the down-looking camera turned about world x
clip_m: [0.75, 1.1]              # depth PNG clip range (clip_start, clip_end)
min_bricks: 4                    # bricks per scene, uniform in [min_bricks, max_bricks]
max_bricks: 12
brick_size_m: [0.10, 0.05, 0.035]  # x, y, z; holes go through along z
n_holes: 3                       # in a row along x
hole_radius_m: 0.011
bin_inner_size_m: [0.5, 0.4]     # x, y
bin_wall_height_m: 0.1
noise_sigma_m: 0.0005            # depth noise sigma = noise_sigma_m + noise_sigma_quadratic_per_m * z^2
noise_sigma_quadratic_per_m: 0.001
edge_jump_m: 0.01                # depth steps above this lose depth (edge dropout)
dropout_blobs: 6                 # at most this many random depth holes per scene
depth_sensor: gaussian           # gaussian (the above), kinect (+ the projector's shadow band beside each depth
                                 # step), realsense (+ dropout on dark, shiny and oblique surfaces)
projector_baseline_m: 0.075      # kinect: camera-to-projector baseline along image x
dropout_share: 0.5               # realsense: share of the image's pixels without depth
bin_hue_offset: [0.2, 0.8]       # the bin's hue: the bricks' plus a value drawn in this range, turns
light_scale: 1.0                 # the light's ambient and diffuse coefficients, as drawn, times this

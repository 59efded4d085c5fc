# The pick pose of a chosen mask (binpick/picking/pose.py) and the single-frame pick
# (`python -m binpick pick`, `binpick.pick`).
surface_tolerance_mm: 2.0  # a face of the mask: its pixels within this of one plane; the pick takes the nearest face the disc fits on
disc_radius_mm: 10.0  # radius of the plane-fit disc around the contact point, millimetres
min_plane_points: 30  # valid-depth pixels (and plane inliers) a pose needs
top_k: 5  # ranked candidates a single-frame pick returns, each with its pose

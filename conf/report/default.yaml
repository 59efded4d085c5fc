# The report stage (stages/report.py). Its tables list the weight configurations of
# `configurations` (conf/config.yaml) in that order, then the topmost mask.
overlay_configuration: final  # whose best masks the overlay montage shows against the topmost
overlay_frames: 6  # frames in the montage, evenly spaced over the dataset
ranked_configuration: final  # whose ranked candidates (of its ranked frame) are drawn
bootstrap_resamples: 2000  # resamples of the frames for the 95 % intervals
seed: 0
table2_frame: null  # Table 2 (per object of one frame); null = the ninth frame (the thesis's brick_0_008), or the last
table4_frames: []  # Table 4 (the topmost mask per frame); [] = table4_frame_count frames evenly spaced
table4_frame_count: 6

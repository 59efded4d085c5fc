# Bin-clearing episodes (binpick/trial/episodes.py): the generator's first scenes, each cleared
# once per listed weight configuration, by the score stage (depth_only is the topmost mask).
configurations: [final, depth_only]
scenes: 5  # scenes 0-4 of the synth config (the default data's first five piles)
attempts_per_object: 2.0  # an episode stops after twice as many attempts as it has bricks

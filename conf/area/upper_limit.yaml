# Penalise only areas above 15 % of the image.
mode: upper_limit

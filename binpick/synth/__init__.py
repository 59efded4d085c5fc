"""The synthetic bricks generator (pybullet); only the `synth` stage imports it."""

"""Physics pick trials (pybullet). The names their results use live here, free of pybullet: the
report reads trials without simulating."""

OUTCOMES = ("success", "wrong_object", "dragged_others", "no_contact", "no_seal", "force_exceeded")  # of one trial
NO_POSE = "no_pose"  # a chosen mask without a pick pose: nothing to try
ATTACHED = ("success", "wrong_object", "dragged_others", "force_exceeded")  # outcomes where the cup held a body
ORACLE = "oracle"  # the choice name of the oracle's trials

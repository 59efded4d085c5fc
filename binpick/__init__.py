"""Choosing the best object to pick from SAM mask proposals with RGB-D geometry."""


def __getattr__(name: str):
    """`binpick.pick(frame, ...)`, the single-frame pick (binpick/picking/picker.py), imported on first use."""
    if name == "pick":
        from binpick.picking.picker import pick

        return pick
    raise AttributeError(f"module 'binpick' has no attribute {name!r}")

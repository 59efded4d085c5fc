"""Mask proposals: the record schema, the backends, the per-frame cache and proposal quality."""

"""Choosing the best object to pick from SAM mask proposals with RGB-D geometry."""

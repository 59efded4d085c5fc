"""Per-mask features (the thesis's terms) and the scorer that picks the best mask per frame."""

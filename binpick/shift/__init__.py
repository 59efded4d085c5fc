"""The cell-shift benchmark (binpick/shift/cells.py)."""

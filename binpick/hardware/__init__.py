"""Programs for the hardware of a cell (cameras); no pipeline stage imports them."""

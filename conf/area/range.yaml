# Thesis code: ideal area 2 %-5 % of the image (the thesis tables use it).
mode: range

#!/usr/bin/python3
"""check_screenshot.py SHOT.png: prints the share of the screenshot that is not page background
and the number of pixels in the figures' blue (matplotlib's tab:blue, the heading and its error),
so the test can tell a rendered report from a blank or broken page."""
import sys

import matplotlib.image

image = matplotlib.image.imread(sys.argv[1])[:, :, :3]
not_white = (image < 0.97).any(axis=2).mean()
blue = ((abs(image[:, :, 0] - 0.12) < 0.08) & (abs(image[:, :, 1] - 0.47) < 0.08) &
        (abs(image[:, :, 2] - 0.71) < 0.08)).sum()
print(f"{not_white:.4f} {int(blue)}")

"""Touch-up from a photo: what the painting lacks, planned as a plan of its own.

``paintplan touchup PLAN_DIR PHOTO -o DIR`` (:func:`touchup`):

1. :mod:`.register`: the sheet's four corners in the photo (found, or ``--corners``), the
   photo warped onto the canvas raster (0.5 mm pixels), its light and white balance taken
   out with the bare paper as the white reference;
2. :mod:`.compare`: the intended painting (:func:`intended_painting`, the one switch point
   for the canvas model) against the photo in CIELAB (CIEDE2000, forgiving 0.5 mm of
   registration and blur); perceptible differences on paint are defects; a photo that
   agrees with less than half the painting is refused (another painting);
3. :mod:`.pieces`: the parts of the plan's own strokes over the defects (each defect pixel
   is repaired by the stroke on top there, in its pot colour; nothing is planned over
   paint that is right; the plan's order keeps light under dark);
4. the pipeline (:func:`planner.pipeline.run`) plans, validates and writes them as a plan
   folder, whose preview shows photo | difference | touch-up strokes.
"""

from planner.touchup.compare import Comparison, Intended, compare, intended_painting
from planner.touchup.pieces import touchup_strokes
from planner.touchup.register import PhotoError, find_corners, registration_error
from planner.touchup.run import TouchupResult, read_photo, register_photo, touchup

__all__ = [
    "Comparison",
    "Intended",
    "PhotoError",
    "TouchupResult",
    "compare",
    "find_corners",
    "intended_painting",
    "read_photo",
    "register_photo",
    "registration_error",
    "touchup",
    "touchup_strokes",
]

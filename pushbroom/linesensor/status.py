"""The one status vocabulary of every ground-to-image and image-to-ground result.

Each point of a ``project`` or ``localize`` batch gets one of these codes instead of an
exception in the middle of the batch; a number comes with ``OK`` only (every other status
leaves the point's coordinates NaN):

=====  ==================  ================================================================
code   name                meaning
=====  ==================  ================================================================
0      ``ok``              converged and verified: the ground point lies on the pixel's ray
                           within the sensor's stated tolerance
1      ``outside_time``    not seen during the time span of the image (its rows) or of the
                           trajectory; for ``localize`` a row outside the image or a time
                           outside the trajectory
2      ``outside_detector`` seen in the time span, but off the detector line (its column is
                           outside -0.5 .. n_cols - 0.5)
3      ``behind``          the point lies behind the sensor (the ray would have to run
                           backwards)
4      ``missed``          the pixel's ray does not meet the surface (above the horizon, a
                           plane it runs parallel to, off the DEM)
5      ``not_converged``   the search did not converge, or its result failed the verification
=====  ==================  ================================================================
"""

from __future__ import annotations

import numpy as np

__all__ = ["OK", "OUTSIDE_TIME", "OUTSIDE_DETECTOR", "BEHIND", "MISSED", "NOT_CONVERGED",
           "STATUS_NAMES", "status_names"]

OK = 0
OUTSIDE_TIME = 1
OUTSIDE_DETECTOR = 2
BEHIND = 3
MISSED = 4
NOT_CONVERGED = 5

#: code -> the name written in CSV outputs and reports
STATUS_NAMES = {
    OK: "ok",
    OUTSIDE_TIME: "outside_time",
    OUTSIDE_DETECTOR: "outside_detector",
    BEHIND: "behind",
    MISSED: "missed",
    NOT_CONVERGED: "not_converged",
}


def status_names(status) -> np.ndarray:
    """The names (str array) of an array of status codes."""
    codes = np.asarray(status, dtype=np.int64)
    names = np.array([STATUS_NAMES[k] for k in sorted(STATUS_NAMES)], dtype=object)
    return names[codes]

"""Import every built-in reader so that it registers itself."""

import synpipe.io.limits  # noqa: F401  (registers the MMM reference model as an auxiliary file)
from synpipe.io import (  # noqa: F401
    angles,
    calibration_files,
    cyberglove,
    docs,  # noqa: F401  (documentation files, an auxiliary kind: last)
    glove,
    kinect,
    mmm,
    mmm_sensors,
    mvnx,
    posture,  # noqa: F401  (after cyberglove: its sniff is the narrower)
    rosbag,
)

"""Import every built-in reader so that it registers itself."""

import synpipe.io.limits  # noqa: F401  (registers the MMM reference model as an auxiliary file)
from synpipe.io import angles, calibration_files, cyberglove, glove, kinect, mmm, mmm_sensors, mvnx, rosbag  # noqa: F401

# TUM RGB-D freiburg2 (Kinect), published intrinsics and distortion.
width: 640
height: 480
fx: 520.9
fy: 521.0
cx: 325.1
cy: 249.7
distortion: [0.2312, -0.7849, -0.0033, -0.0001, 0.9172]
depth_scale: 5000.0
depth_correction: 1.031

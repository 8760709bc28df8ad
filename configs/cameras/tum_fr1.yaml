# TUM RGB-D freiburg1 (Kinect), published ROS-calibrated intrinsics and distortion.
width: 640
height: 480
fx: 517.3
fy: 516.5
cx: 318.6
cy: 255.3
distortion: [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]
depth_scale: 5000.0
depth_correction: 1.035  # fr1 depth reads short; metres = raw / depth_scale * correction

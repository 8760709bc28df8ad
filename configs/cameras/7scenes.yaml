# Microsoft 7-Scenes (Kinect v1), the dataset's recommended intrinsics. Raw 7-Scenes depth
# is in millimetres (depth_scale 1000); 0 and 65535 mean no measurement.
width: 640
height: 480
fx: 585.0
fy: 585.0
cx: 320.0
cy: 240.0
distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 1000.0
invalid_depth: [0, 65535]

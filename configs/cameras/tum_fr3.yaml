# TUM RGB-D freiburg3 (Asus Xtion), factory-undistorted images.
width: 640
height: 480
fx: 535.4
fy: 539.2
cx: 320.1
cy: 247.6
distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 5000.0

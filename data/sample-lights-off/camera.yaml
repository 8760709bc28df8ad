# 7-Scenes redkitchen, converted to 1/5000 m depth. Colour camera: the focal COLMAP estimated
# from the 7-Scenes colour images; depth: its own camera (the dataset's 585 intrinsics), not
# registered to colour, so semnav resamples it (see configs/cameras/7scenes.yaml).
# distortion: OpenCV k1 k2 p1 p2 k3.
width: 640
height: 480
fx: 525.505
fy: 525.505
cx: 320.0
cy: 240.0
distortion: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 5000.0  # depth PNG units per metre
depth_camera: {fx: 585.0, fy: 585.0, cx: 320.0, cy: 240.0}

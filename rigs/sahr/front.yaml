%YAML:1.0
---
# Example intrinsics of a 1920×1080 webcam-class camera; replace with the
# result of your own calibration (OpenCV FileStorage or ROS camera_info YAML).
image_width: 1920
image_height: 1080
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1400., 0., 959.5, 0., 1400., 539.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]

# Hand-written in the format of ROS's camera_calibration / camera_info_manager calibration
# files (block-style data lists, one number a line, as camera_info_manager writes them in
# some versions); not the output of a real calibration. Values: a 1280x1024 camera close to
# paper 000's cam_right, with a projection matrix that differs from K as camera_calibration's
# monocular P (OpenCV's optimal new camera matrix) does; one coefficient in the exponent form
# yaml-cpp prints.
image_width: 1280
image_height: 1024
camera_name: cam_right
camera_matrix:
  rows: 3
  cols: 3
  data:
    - 1046.71234
    - 0
    - 631.20418
    - 0
    - 1051.0883
    - 559.87021
    - 0
    - 0
    - 1
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
    - -0.0912
    - 0.0518
    - 0.00041
    - -3.5e-04
    - -0.0047
rectification_matrix:
  rows: 3
  cols: 3
  data:
    - 1
    - 0
    - 0
    - 0
    - 1
    - 0
    - 0
    - 0
    - 1
projection_matrix:
  rows: 3
  cols: 4
  data:
    - 1021.33862
    - 0
    - 630.1157
    - 0
    - 0
    - 1038.90405
    - 558.41876
    - 0
    - 0
    - 0
    - 1
    - 0

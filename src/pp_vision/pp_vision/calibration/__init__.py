"""Calibrating a real rig: intrinsics from checkerboard images (`rig_calibration`), the
cameras' poses from table features and boards (`table_calibration`), and the ROS
`camera_calibration` / CameraInfo format of a camera's calibration (`camera_info`)."""

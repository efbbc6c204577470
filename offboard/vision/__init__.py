"""Vision: camera model and calibration, marker detection, image bearings with latency
compensation, frame sources, teach by showing, and the virtual camera (virtual.py).
See README.md in this folder. The only package of offboard that imports cv2."""

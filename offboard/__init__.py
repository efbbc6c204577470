"""offboard: image-based visual servoing for PX4 and ArduPilot multirotors.

Conventions everywhere inside this package: SI units and radians; world frame NED, body
frame FRD; quaternions (w, x, y, z) with R(q) mapping FRD body vectors into NED.
"""

__version__ = "0.1.0"

"""The in-process simulated vehicle: rigid body, autopilot emulation, camera, MAVLink server.

May import offboard.types and offboard.frames only; never offboard.control, .link or .dialect
(the SITL keeps its own description of each autopilot: it is the independent check).
"""

"""The in-process simulated vehicle: rigid body, autopilot emulation, camera, MAVLink server.

May import offboard's types, frames, errors and link.base; never offboard.control.
"""

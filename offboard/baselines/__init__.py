"""Baseline visual-servo laws users would pick instead of the backstepping law.

Pure controllers (no I/O, clock or randomness): `ibvs.KinematicIbvs` (ViSP-style image-based
visual servoing -> velocity setpoints) and `pbvs.Pbvs` (the pad's pose from solvePnP ->
position setpoints). Their outputs are `setpoints.VelocitySetpoint` / `PositionSetpoint`,
which `setpoints.position_target_fields` turns into SET_POSITION_TARGET_LOCAL_NED fields.
"""

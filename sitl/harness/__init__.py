"""The harness that flies the product on the simulated vehicle: the ideal loop, lockstep
missions, the public testing API (`sitl.harness.testing`, pytest plugin) and the `sim`,
`tune`, `sitl` commands. May import everything in `offboard` and `sitl`; nothing in
`offboard` or in the vehicle (`sitl` outside this package) imports it.
"""

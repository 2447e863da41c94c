"""The simulated leg: the engine seam and table (engines.py), the built-in implicit engine,
the MuJoCo engine, and the emulated sensors and command delay between a leg and its
controller."""

"""What keeps the leg safe: the input checks and their reason codes, the supervisor's
watchdog, heartbeat, e-stop and safe torque, the driver's actuator guard with its thermal
model, and the health levels the diagnostics report."""

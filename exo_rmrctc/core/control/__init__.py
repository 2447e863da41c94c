"""The control laws: the reference model (loop 1), the joint-level laws (loop 2) with their
interface, the disturbance observer, the table of laws by name, and the operating modes."""

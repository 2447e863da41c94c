"""The graph's three runtime loops (plant, joint controller, reference model) without ROS,
their schedule (lockstep or real time), the timing grid and statistics, and the model's
restart."""

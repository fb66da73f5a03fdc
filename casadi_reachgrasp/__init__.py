"""casadi_reachgrasp: choose which grasp to take while optimising how to reach it."""

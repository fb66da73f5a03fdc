"""Execution of an exported motion on the whole simulated robot, in MuJoCo."""

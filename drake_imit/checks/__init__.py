"""Checks of a reproduction: the Drake simulation, the robot set-up."""

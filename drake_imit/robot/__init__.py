"""The robot and demonstrator models: kinematics, plant builders, table and torso clearance."""

"""Robot and demonstrator URDF models, package data (ROS package ``drake_imit_models``)."""

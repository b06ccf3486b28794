"""Robot and demonstrator URDF models, shipped as package data (ROS package ``drake_imit_models``)."""

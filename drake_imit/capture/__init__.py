"""Motion-capture input: marker sets, C3D and BVH readers, IK on the demonstrator model, trials."""

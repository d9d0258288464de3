"""What to draw, as pure data, and its size on a screen: the Scene and camera,
the monitor's viewing geometry, the photodiode patch."""

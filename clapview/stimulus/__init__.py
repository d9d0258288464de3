"""What a stimulus is and what it is made of: clapview.stimulus.schedules composes a
condition, its magnitude, overrides, control and motion into its schedule and animation,
from the noise series (series_files) and the motions (motion_library)."""

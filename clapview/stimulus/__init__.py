"""What a stimulus is and what it is made of: clapview.stimulus.schedules composes a
condition, its magnitude, overrides, control and motion into its schedule and animation."""

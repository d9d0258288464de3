"""Files made headless from a stimulus: frames, videos and reference traces
(offscreen, encoding), and the figure's motion as motion-capture files."""

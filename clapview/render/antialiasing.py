"""The renderer's anti-aliasing modes and defaults, apart from the GL code: the command
line and the apps name them without importing moderngl."""

MODES = ("analytic", "msaa", "fxaa", "none")
DEFAULT = "analytic"
DEFAULT_SAMPLES = 4  # for MSAA; the renderer lowers it to what the driver offers

"""The renderer's anti-aliasing modes and defaults, apart from the GL code: the command
line and the apps name them without importing moderngl."""

from clapview import defaults

MODES = ("analytic", "msaa", "fxaa", "none")
DEFAULT = defaults.ANTIALIAS
DEFAULT_SAMPLES = defaults.SAMPLES

"""clapview: hand-clapping animation with 1/f^beta fluctuation (Yamada, Sato, Asoh)."""

from importlib import metadata

try:
    __version__ = metadata.version("clapview")
except metadata.PackageNotFoundError:  # run from a checkout that was never installed
    __version__ = "unknown"

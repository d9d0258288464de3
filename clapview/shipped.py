"""Where the shipped folders are: the top-level `shaders/` and `stimuli/` of the checkout
(the design card's layout), which an installed wheel carries inside the package as
`clapview/data/shaders` and `clapview/data/stimuli` (pyproject's package-dir)."""

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent


def folder(name):
    """The shipped folder `name` ("shaders" or "stimuli"): the installed copy, else the
    checkout's (a source tree, or an editable install)."""
    installed = PACKAGE / "data" / name
    return installed if installed.is_dir() else PACKAGE.parent / name

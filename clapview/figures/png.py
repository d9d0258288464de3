"""matplotlib, headless: the one way a figure becomes PNG bytes."""

import io

import matplotlib

matplotlib.use("Agg")


def figure_png(figure, dpi):
    """The figure as PNG bytes at `dpi`; the figure is closed."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    plt.close(figure)
    return buffer.getvalue()

"""Figures as PNG (matplotlib, headless): the one way a figure becomes bytes,
and the paper's figures 3-5."""

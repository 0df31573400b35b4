"""Hydra configs of the experiments app (``python -m soppi_gym``), shipped inside the package."""

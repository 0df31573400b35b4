"""Examples outside the package: costs for stock Gymnasium MuJoCo envs that soppi_gym ships no cost for."""

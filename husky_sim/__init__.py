"""husky-sim: a headless MuJoCo simulation of a Clearpath Husky A200 and its navigation stack."""

__version__ = "0.1.0"

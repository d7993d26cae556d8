"""A stand-in for Colab's ``google.colab`` package: what the lessons call, and nothing else."""

from google.colab import output  # noqa: F401

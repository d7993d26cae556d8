"""What the notebooks need beside the library: the Colab/Jupyter setup, the α/β widgets, rendering,
finding the committed results, storing widget pictures, and each lesson's helpers.

Imports the other layers; nothing imports it but the notebooks (and ``scripts/set_repo.py``).
"""

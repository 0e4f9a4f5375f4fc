"""Shared test settings: headless rendering, quiet warnings."""

import os
import warnings

os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
os.environ.setdefault("MPLBACKEND", "Agg")
warnings.filterwarnings("ignore", message="The problem has an expression with dimension greater than 2")

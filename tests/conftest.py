"""Shared fixtures: headless matplotlib for every test."""

import matplotlib

matplotlib.use("Agg")

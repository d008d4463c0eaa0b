"""Numeric kernels: pure array functions over a leading frame axis."""

"""Compiled planning kernels: the numba template the generated modules specialise, and the VI kernels."""

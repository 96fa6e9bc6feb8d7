"""Experiments: the end-to-end pipeline and its report."""

"""Benchmarks that measure and print a table (run through ``cfpred bench`` or ``benchmarks/``)."""

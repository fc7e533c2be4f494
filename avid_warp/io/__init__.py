"""Sinks and files: the HDF5 recorder and its file format, output-path rules, USD export."""

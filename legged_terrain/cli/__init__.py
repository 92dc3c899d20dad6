"""The legged-terrain command line, one module per command."""

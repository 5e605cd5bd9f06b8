"""The `legvision` command line: one module per command, over the library layers."""

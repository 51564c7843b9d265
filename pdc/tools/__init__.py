"""Command-line tools beside the pipeline: ``python -m pdc.tools.<name> --help``."""

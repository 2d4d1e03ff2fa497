"""Command-line entry points of the ground station (``python -m gcs_scripts.tools.<name>``)."""

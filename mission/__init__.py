"""Mission files, launch descriptions, the launcher/supervisor and the rollerwalk CLI."""

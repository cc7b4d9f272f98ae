"""eva-gym: see README.md."""

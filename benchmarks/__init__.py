"""eva-gym benchmarks: python -m benchmarks."""

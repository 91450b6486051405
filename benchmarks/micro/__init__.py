"""Micro-benchmarks: the speed of one stage or call, side by side with its peers."""

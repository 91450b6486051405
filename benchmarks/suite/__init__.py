"""The plan-quality suite (``python -m benchmarks``): its cases, metrics, baselines,
runner and report."""

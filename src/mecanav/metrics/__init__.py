"""Metrics: pure functions over a recorded run."""

from mecanav.metrics.run_metrics import path_length, smoothness, summarize

__all__ = ["path_length", "smoothness", "summarize"]

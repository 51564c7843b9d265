"""Evaluation: metrics, headline rows, reports, videos and MCAP logs (docs/evaluation.md)."""

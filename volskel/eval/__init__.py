"""Metrics, scoring of predicted rigs against references, baselines and reports."""

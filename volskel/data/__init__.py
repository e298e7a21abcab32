"""Datasets, procedural creatures, training targets and augmentation."""

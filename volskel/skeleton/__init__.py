"""Skeleton extraction: from the network's joint and bone probability maps to a rig."""

from .extract import ExtractionSettings, extract_skeleton

__all__ = ["ExtractionSettings", "extract_skeleton"]

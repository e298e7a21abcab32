"""Procedurally generated rigged creatures: body plans -> primitives -> smooth skin -> rig."""

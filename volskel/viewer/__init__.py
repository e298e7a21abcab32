"""A local web viewer: mesh, joints and bones, the granularity slider, pose preview (three.js)."""

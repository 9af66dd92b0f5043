"""GUI panels: widgets to engine calls, results to the scene (one module each)."""

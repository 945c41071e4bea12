"""Figures and video: the plots of plans and episodes, the sweep figures, headless episode video."""

"""Colours shared by the static (Matplotlib) and interactive (Bokeh) figures; no imports."""

#: Colour-blind-safe palette (Okabe & Ito), assigned in order to series/labels.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
           "#000000")
#: colour of measured signals drawn under model predictions
MEASURED_COLOR = "#3a3a3a"

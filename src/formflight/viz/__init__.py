"""Pictures of runs: PNG plots, 3D animations and the HTML report.

The only package that imports matplotlib. Figures are drawn on matplotlib's
Agg canvas (no screen, no pyplot state), so plotting is safe in worker
processes and on machines without a display.
"""

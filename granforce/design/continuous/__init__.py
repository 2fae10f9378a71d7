"""Searches of continuous genes (docs/gates.md, "Searches"): the gradient design by the adjoint
(gene_gradient) and a size design's structured starts (gene_scan)."""

"""A config driven to its files: AFPO runs and random searches (evolve), their seeds side by side or on Dask (seeds, remote), and the gradient design's runs (gradient_run)."""

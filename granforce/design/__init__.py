"""Design on the physics: objectives, the evaluation of patterns, exhaustive enumeration, the gradient design, the search problems, switching plans and where batches of solves run."""

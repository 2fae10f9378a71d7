"""Linear algebra of a packing's stiffness: the banded Cholesky (banded), the sparse Hessian pattern (sparse_hessian) and its sparse factorisations (sparse_ldl)."""

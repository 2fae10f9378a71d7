"""Static equilibria: the sparse static Newton of large packings (large), the stability test (stability) and the adjoint sensitivities (adjoint)."""

"""Physics-free search: the Problem protocol (problem), AFPO (afpo), pattern constraints (constraints), Ctrl-C between generations (stop), Pareto fronts (pareto) and TOPSIS (topsis)."""

"""The optimal control problem (4.41): its model, horizon, cost, constraints, layout and the
solution interface; its solvers live in mpfc_drake.solvers."""

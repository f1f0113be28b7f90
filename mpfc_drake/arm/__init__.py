"""The arm model: n-joint rigid-body dynamics (5.1) and the tool point (5.2b) of any
revolute chain read from a Pinocchio model, as CasADi expressions (dynamics.py, with the
spatial algebra of spatial_algebra.py, the RNEA derivatives of rnea_derivatives.py and the
joint friction of friction.py), one RK4 shooting interval of it with its sensitivities
(discretization.py) and its check against Pinocchio (pinocchio_check.py). It imports
nothing else of the package: the layers above it (the OCP, its solvers, the Drake systems,
the station, the diagram, the studies) build on it."""

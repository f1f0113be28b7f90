"""The solvers of the optimal control problem (mpfc_drake.ocp): the real-time iteration
(rti.py: Gauss-Newton linearization, condensing.py, DAQP through qp.py and daqp_c.py, the
compiled preparation.py, the sparse Riccati QP of riccati.py for long horizons and the
seven-joint arm) and SNOPT or IPOPT on the whole NLP (nlp.py). Each takes the problem
(ocp/problem.py) and answers the Solver protocol of ocp/solution.py; the problem imports
none of them."""

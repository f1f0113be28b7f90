"""Safety of manipulation (thesis Ch. 6): extended obstacle, inevitable set, collision-free MPC.

Modules: ``polytopes`` (set algebra on Drake HPolyhedron/VPolytope), ``unreachable``
(Problems 6.1/6.3, (6.6)), ``inevitable`` ((6.8)-(6.11) and the exact set), ``mpc``
((6.14)-(6.15), App. B), ``campaign`` (closed-loop checks), ``config`` (PROBLEM.yaml),
``example_6_1`` (Example 6.1), ``plotting``, ``cli``.
"""

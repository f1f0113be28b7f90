"""``python -m mpfc_drake.sweep --worker``: one run's process (see mpfc_drake.sweep.run)."""

import sys

from mpfc_drake.sweep.run import worker_main

if sys.argv[1:] != ["--worker"]:
    sys.exit("usage: python -m mpfc_drake.sweep --worker (run by the sweep; see "
             "`mpfc-drake sweep --help`)")
sys.exit(worker_main())

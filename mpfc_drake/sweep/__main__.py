"""``python -m mpfc_drake.sweep --worker``: one run's process (see mpfc_drake.sweep.run);
``--forkserver [SCENARIO OVERRIDES_JSON]``: the sweep's fork server (mpfc_drake.sweep.forkserver).
"""

import sys

if sys.argv[1:2] == ["--forkserver"]:
    from mpfc_drake.sweep.forkserver import serve
    from mpfc_drake.sweep.run import worker_main

    sys.exit(serve(sys.argv[2:], worker_main))
if sys.argv[1:] != ["--worker"]:
    sys.exit("usage: python -m mpfc_drake.sweep --worker (run by the sweep; see "
             "`mpfc-drake sweep --help`)")
from mpfc_drake.sweep.run import worker_main  # noqa: E402

sys.exit(worker_main())

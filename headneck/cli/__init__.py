"""The ``headneck`` command (:func:`main`, :mod:`.main`) with its ``study``/``sweep`` (:mod:`.study`),
``sensitivity`` (:mod:`.sensitivity`) and ``fit`` (:mod:`.fit`) subcommands; thin over the library.

``headneck.cli`` was one module before 0.2; its names are re-exported here.
"""

import os as _os

#: BLAS threads for the command's own process, set before numpy loads unless the environment sets them
#: (the pool's workers get the same, ``headneck.studies.pool._WORKER_ENV``). The toolkit's matrices are at
#: most ~150 x 150, where OpenBLAS's extra threads do no useful work; started, they spin: numpy's and
#: SciPy's OpenBLAS each start a thread a core at import and again after every fork, and those threads
#: took ~0.45 s of CPU a 69-case study on 2 cores (perf: ``blas_thread_server``, 2.7 % of the study's CPU
#: samples, in the command's process and in its forked workers; threadpoolctl's limit of one thread
#: does not stop them). Measured: `headneck study` 10.5-10.9 s of user CPU against 11.2-11.4 s without.
BLAS_ENV = {"OPENBLAS_NUM_THREADS": "1"}
for _name, _value in BLAS_ENV.items():
    _os.environ.setdefault(_name, _value)

from .main import (  # noqa: E402,F401
    EXIT_FAILED, EXIT_USER_ERROR, RUN_EXIT_CODES, build_parser, main, stopped_note, _cmd_export_sto,
    _cmd_import_osim, _cmd_info, _cmd_metrics, _cmd_simulate, _print_metrics,
)

__all__ = ['main', 'build_parser', 'EXIT_USER_ERROR', 'EXIT_FAILED', 'BLAS_ENV']

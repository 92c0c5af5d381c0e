"""The command-line tools, one module per command, sharing the modules below.

=====================  ======================================================
module                 job
=====================  ======================================================
:mod:`.common`         the shared options, their readers, how a command runs
:mod:`.stop`           exit statuses, the stop signals, :func:`~.stop.run`
:mod:`.output`         the output folder: lock, files, the record run.json
:mod:`.console`        stdout/stderr, terminal tables, the progress bar
:mod:`.workers`        worker processes that stop with the command
                       (:class:`twolink_ctl.forked.WorkerPool`)
:mod:`.drawing`        the figures the commands write, as tasks for workers
:mod:`.simulate`       ``python -m twolink_ctl.simulate``
:mod:`.analyze`        ``python -m twolink_ctl.analyze``
:mod:`.sweep`          ``python -m twolink_ctl.sweep``
=====================  ======================================================

The ``python -m`` entries themselves (:mod:`twolink_ctl.simulate`, ...)
are a few lines that call ``main`` here.
"""

"""The command-line tools, one module per command, sharing :mod:`.common`.

=====================  ======================================================
module                 job
=====================  ======================================================
:mod:`.common`         the shared options and their readers; re-exports the
                       names below, so a command imports from here only
:mod:`.stop`           exit statuses, the stop signals, :func:`~.stop.run`
:mod:`.output`         the output folder: lock, files, the record run.json
:mod:`.console`        stdout/stderr, terminal tables, the progress bar
:mod:`.workers`        worker processes that stop with the command
                       (:class:`twolink_ctl.forked.WorkerPool`)
:mod:`.simulate`       ``python -m twolink_ctl.simulate``
:mod:`.analyze`        ``python -m twolink_ctl.analyze``
=====================  ======================================================

The ``python -m`` entries themselves (:mod:`twolink_ctl.simulate`,
:mod:`twolink_ctl.analyze`) are a few lines that call ``main`` here.
"""

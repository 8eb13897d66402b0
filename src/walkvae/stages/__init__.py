"""The DVC stages, one module each: what a stage does, from its params sections to its written outputs.

``walkvae.stages.<stage>.main(params)`` reads the stage's sections of the composed params, calls the
library (``motion``, ``features``, ``analysis``, ``models`` …: pure computation, readers and writers),
writes the outputs atomically and prints the stage's summary; it returns the exit status.
``pipelines/<stage>.py`` (the command in ``dvc.yaml``) only runs it through :func:`walkvae.errors.run_stage`
with :func:`walkvae.config.load_params`. Library code imports no stage: only the entry points
(:mod:`walkvae.runs`, :mod:`walkvae.cli`) do.
"""

"""The bodies of the ``liftpath`` commands, registered on the typer app in ``liftpath.cli``.

Each command composes the rooms below it (site, learn, plan, evaluate, report, viewer) and
imports them only when it runs, so that ``liftpath --help`` stays quick.
"""

"""Subcommands of the ``xsarm-twist`` command line, one module each.

A subcommand module exposes ``add_parser(subparsers)`` (register its parser, importing nothing
heavy) and ``run(args) -> int`` (do the work; import numpy, core, ROS … here). ``xsarm_twist.cli``
lists the module names in ``SUBCOMMANDS``.
"""

"""
The offline command line's subcommands, one module each: its arguments and its run.

fit.py (from static samples or a bag), estimate.py (a file, or `--causal` / `--bag` as the
estimator node through tools/replay.py), nominal.py, simulate.py, plan.py, identify.py,
report.py. Each has add_parser(commands), which adds its subcommand with its options and
sets run(args, out) to run it; tools/cli.py dispatches. May import core/, sim/ and tools/
(arguments.py, bag.py, replay.py, validation.py); no node module: what a node's default is
comes from its home in core, the estimator node's pipeline through replay.py alone.
"""

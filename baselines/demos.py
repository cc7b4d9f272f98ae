"""``python -m baselines.demos``: the name issue 21 gives the labelling command; the command itself
is :mod:`baselines.expert.demos` (the same arguments, e.g. ``--env EvaCrawl-v1 --episodes N
--workers W [--address ADDR]``)."""
import sys

from baselines.expert.demos import main

if __name__ == "__main__":
    sys.exit(main())

"""What the simulation's commands share: argparse types and the generated blocks of doc/."""

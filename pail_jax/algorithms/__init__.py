"""Update rules of PAIL and its baselines (methods are configurations of one train step)."""

"""Stage 5 of the tree: the whole pipeline as one command (``telecatch pipeline``) and its report."""

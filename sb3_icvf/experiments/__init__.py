"""The paper's experiments (gridworld, maze, Atari, embodiment swap, offline sanity checks), one module each."""

__all__: list[str] = []  # import the experiment modules themselves

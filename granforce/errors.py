"""The one exception type that means "the user gave bad input"."""


class UserError(Exception):
    """Bad input: the CLI prints the message as one line on stderr and exits with code 2.

    The message must name the offending file, key or value.
    """


class Interrupted(Exception):
    """Ctrl-C or SIGTERM stopped a command: the CLI prints the message (what was kept, and how
    to go on) as one line on stderr and exits with code 130."""

"""The one exception type the core raises for bad input."""


class InputError(ValueError):
    """
    Bad user input: a file, a parameter or a message that cannot be used.

    The message is one line that names the offending item; the command line prints it
    and exits with code 2, the nodes log it and keep running or refuse to start.
    """


class MessageError(InputError):
    """
    A sample that cannot be used; `kind` groups the reasons for counting and warnings.

    A message the nodes cannot read, or a sample the stream cannot pair or place in time.
    """

    def __init__(self, kind, text):
        super().__init__(text)
        self.kind = kind

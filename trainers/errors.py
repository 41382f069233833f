"""The error type for bad user input (config, files, robot models): the CLI prints its message as one line."""


class UserInputError(ValueError):
    """Bad input from the user; the message names the problem and the fix."""

"""A transcription registered under the built-in name "lg": ocpkit must refuse it."""

from transcriptions.lg import LG


class NotLG(LG):
    """Must never be used: the built-in "lg" wins."""

    name = "lg"

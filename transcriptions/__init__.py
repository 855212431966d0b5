"""Transcription methods: pseudospectral node maths and collocation schemes."""

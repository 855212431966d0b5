"""Deliberately broken ocpkit plugins (see README.md)."""

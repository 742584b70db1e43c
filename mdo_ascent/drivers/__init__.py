"""Optimizer drivers."""

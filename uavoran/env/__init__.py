"""Gymnasium environments and named scenarios."""
